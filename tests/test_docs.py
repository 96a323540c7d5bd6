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


def _code_block_lines(text: str):
    block = False
    for line in text.splitlines():
        if line.startswith("```"):
            block = not block
        elif block:
            yield line


def _doc_pages():
    return [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def test_every_wristctl_command_in_the_docs_code_blocks_parses():
    """Each `wristctl ...` line a reader would copy from the README's and docs' code blocks names
    options that exist, with values they accept (parsed by the CLI itself, not run: the run ones
    need a device). Only the README's `wristctl sim` lines were checked before, by running them."""
    import shlex

    import click

    from wristctl.cli import main

    checked, bad = 0, []
    for page in _doc_pages():
        for line in _code_block_lines(page.read_text()):
            for part in line.split(" #")[0].split("&&"):
                words = shlex.split(part.split(">")[0])
                if not words or words[0] not in ("wristctl", ".venv/bin/wristctl"):
                    continue
                cmd, args = main, words[1:]
                while isinstance(cmd, click.Group) and args and args[0] in cmd.commands:
                    cmd, args = cmd.commands[args[0]], args[1:]
                try:
                    cmd.make_context(" ".join(words[:len(words) - len(args)]), args)
                    checked += 1
                except click.ClickException as exc:
                    bad.append(f"{page.name}: {part.strip()}: {exc.format_message()}")
    assert not bad, "\n".join(bad)
    assert checked >= 20, checked


def test_every_file_the_docs_name_exists():
    import glob as globmod

    missing = []
    for page in _doc_pages():
        for path in re.findall(r"`((?:firmware|host|protocol|sim|tests|docs|scripts)/[^` ]+)`", page.read_text()):
            path = path.split("::")[0].rstrip(".,:")
            if not globmod.glob(str(REPO / path)):
                missing.append(f"{page.name}: {path}")
    assert not missing, missing


def test_the_new_law_recipe_names_what_is_there():
    """docs/contributing.md's steps for a new controller law name these places: each must still be one."""
    page = (REPO / "docs/contributing.md").read_text()
    places = {
        "firmware/core/control.h": ["enum class ControllerKind", "control_step(", "struct AxisControl"],
        "firmware/core/device.cpp": ["Device::cmd_start(", "proto::Controller::k", "case Param::k"],
        "protocol/messages.toml": ["[enums.controller]", "[[param]]", 'config = "controller.'],
        "host/wristctl/config.py": ["GAIN_SCHEMA"],
        "host/wristctl/firmware/tables.py": ["CONTROLLER_IDS", "PARAMS:", "def derive("],
        "host/wristctl/control/__init__.py": ["CONTROLLERS = {", "def make_controller("],
        "host/wristctl/tuning/objective.py": ["TUNED:"],
        "tests/test_fixed_controllers.py": ["list(fwt.CONTROLLER_IDS)", "def test_pid_matches_its_oracle_over_a_run"],
    }
    for path, names in places.items():
        assert f"`{path}`" in page, path
        src = (REPO / path).read_text()
        assert all(n in src for n in names), (path, [n for n in names if n not in src])
    assert "docs/contributing.md" in (REPO / "README.md").read_text()


def test_the_firmware_controllers_are_the_protocols_and_the_cli_offers_them():
    """One list: protocol/messages.toml's [enums.controller] numbers them, CONTROLLER_IDS must agree,
    and the --controller choices of sim, run, tune and compare come from it (four copies by hand before)."""
    import click

    from wristctl.cli import main
    from wristctl.config import HOST_ONLY_CONTROLLERS
    from wristctl.firmware.tables import CONTROLLER_IDS
    from wristctl.link.table_gen import TABLE

    assert CONTROLLER_IDS == TABLE["enums"]["controller"]["values"]
    firmware = list(CONTROLLER_IDS)
    for command, expected in (("sim", firmware + list(HOST_ONLY_CONTROLLERS)), ("run", firmware), ("tune", firmware),
                              ("compare", firmware + list(HOST_ONLY_CONTROLLERS))):
        opt = next(p for p in main.commands[command].params if p.name in ("controller", "controllers"))
        assert isinstance(opt.type, click.Choice) and list(opt.type.choices) == expected, command
