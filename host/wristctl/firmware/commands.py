"""`wristctl firmware ...`: the firmware's generated files.

    wristctl firmware tables --config PATH --out PATH
"""
from __future__ import annotations

import json
from pathlib import Path

import click

from ..cli_types import warn_config
from ..config import ConfigError, load_config
from . import tables as fwtables


@click.group(name="firmware", epilog="""\b
Examples:
  wristctl firmware tables --check                  # is tables_gen.h the shipped config's?
  wristctl firmware tables --config my-wrist.toml   # for my wrist (then make avr, wristctl flash)
""")
def firmware() -> None:
    """Firmware build helpers: tables and parameters generated from a wrist config."""


@firmware.command("tables", epilog="""\b
Examples:
  wristctl firmware tables --check                      # is tables_gen.h the shipped config's?
  wristctl firmware tables --config my-wrist.toml       # regenerate it for my wrist (then make avr, flash)
  wristctl firmware tables --config my-wrist.toml --out /tmp/tables_gen.h
  wristctl firmware tables --check --json               # one JSON object on stdout (for scripts)
""")
@click.option("--config", "config_path", default=None, metavar="PATH",
              help="wrist config (TOML file or shipped name; default: prisma-wrist)")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), default=None, metavar="PATH",
              help="header to write (default: firmware/core/tables_gen.h of this source tree)")
@click.option("--check", is_flag=True, help="do not write; fail if the header differs from what the config gives")
@click.option("--json", "as_json", is_flag=True,
              help="one JSON object on stdout: the header, the config and its hash, written or up_to_date (--check)")
def tables_cmd(config_path: str | None, out_path: Path | None, check: bool, as_json: bool) -> None:
    """Generate the firmware's tables_gen.h (tanh, TMB, tendon lengths, fixed-point parameters)."""
    try:
        cfg = load_config(config_path)
        warn_config(cfg)
        text = fwtables.render_header(cfg)
    except ConfigError as exc:
        raise click.ClickException(str(exc)) from None
    out = out_path or fwtables.repo_header_path()
    about = {"out": str(out), "config": cfg.name, "config_hash": cfg.hash}
    if check:
        current = out.read_text(encoding="utf-8") if out.exists() else ""
        up_to_date = current == text
        if as_json:  # (printed before a mismatch's error: a script reads the object, and the exit code 1)
            click.echo(json.dumps({**about, "up_to_date": up_to_date}))
        if not up_to_date:
            raise click.ClickException(f"{out} does not match config {cfg.name} (hash {cfg.hash}): regenerate it")
        if not as_json:
            click.echo(f"{out}: up to date with {cfg.name} (hash {cfg.hash})")
        return
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise click.ClickException(f"--out {out}: {exc.strerror or exc}") from None
    click.echo(json.dumps({**about, "written": True}) if as_json else f"wrote {out} from {cfg.name} (hash {cfg.hash})")


if __name__ == "__main__":
    firmware()
