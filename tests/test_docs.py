"""Copies in the docs that must not drift from their one source."""
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wiring_table_matches_pins_h():
    pins = (REPO / "firmware/avr/pins.h").read_text()
    rows = re.findall(r"//\s+(M\d)\s+index \d\s+(OC\dA)\s+(P[A-L]\d)\s+Arduino (D\d+)\s+(P[A-L]\d)\s+Arduino (D\d+)\s+(P[A-L]\d)\s+Arduino (D\d+)", pins)
    assert len(rows) == 4
    doc = (REPO / "docs/real-wrist.md").read_text()
    for motor, oc, step_port, step_d, dir_port, dir_d, en_port, en_d in rows:
        line = next(l for l in doc.splitlines() if l.startswith(f"| {motor} "))
        cells = [c.strip() for c in line.split("|")]
        assert cells[3].startswith(f"{step_d} ({step_port}, {oc}"), line
        assert cells[4] == f"{dir_d} ({dir_port})" and cells[5] == f"{en_d} ({en_port})", line


def test_readme_links_the_real_wrist_page():
    assert "docs/real-wrist.md" in (REPO / "README.md").read_text()


def test_every_wristctl_sim_command_in_the_readme_runs():
    """The README's `wristctl sim` lines, exactly as printed (plus --no-save), must work."""
    import shlex

    from click.testing import CliRunner

    from wristctl.cli import main

    lines = [l.split("#")[0].strip() for l in (REPO / "README.md").read_text().splitlines()]
    # a line that reads a tune result needs the tune line before it: that pair is test_tuning's
    commands = [l for l in lines if l.startswith(".venv/bin/wristctl sim") and ".json" not in l]
    assert len(commands) >= 5
    for line in commands:
        args = shlex.split(line)[1:] + ["--no-save"]
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 0, f"{line}: {res.output}"


def test_readme_trajectory_table_matches_the_catalogue():
    from wristctl.trajectories import CATALOGUE

    readme = (REPO / "README.md").read_text()
    for name, (defaults, _fn, what) in CATALOGUE.items():
        params = ", ".join(f"{k}={v:g}" for k, v in defaults.items())
        assert f"| `{name}` | {what} | {params} |" in readme, name
    rows = re.findall(r"^\| `([a-z0-9-]+)` \| .* \| [a-z_]+=", readme, re.M)
    assert sorted(rows) == sorted(CATALOGUE), rows


def _commands(cmd, path):
    yield path, cmd
    for name, sub in getattr(cmd, "commands", {}).items():
        yield from _commands(sub, [*path, name])


def test_every_command_has_help_with_an_example_of_itself():
    """What the main help promises ("wristctl COMMAND --help: every option, with examples"), for every
    command and subcommand there is and will be."""
    import click

    from wristctl.cli import main

    missing = []
    for path, cmd in _commands(main, ["wristctl"]):
        text = cmd.get_help(click.Context(cmd, info_name=" ".join(path)))
        name = " ".join(path)
        if not any(line.strip() == name or line.strip().startswith(name + " ") for line in text.splitlines()):
            missing.append(name)
    assert missing == [], f"no example line in the --help of: {', '.join(missing)}"


def test_the_main_help_names_the_commands_whose_port_wristctl_port_sets():
    import click

    from wristctl.cli import main

    text = main.get_help(click.Context(main, info_name="wristctl"))
    env = text[text.index("WRISTCTL_PORT"):text.index("Options:")]
    follow = {path[1] for path, cmd in _commands(main, ["wristctl"])
              if any(p.name == "port" and p.envvar == "WRISTCTL_PORT" for p in cmd.params)}
    assert follow == {"run", "hello", "params", "estop"}
    named = set(re.findall(r"\b[a-z]+\b", env.split("(unset")[0]))
    assert follow <= named and "flash" not in named, env
