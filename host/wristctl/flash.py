"""`wristctl flash`: write the AVR image to an Arduino Mega 2560 through its bootloader.

The Mega's stk500v2 bootloader is avrdude's "wiring" programmer at 115200 baud; -D keeps the
bootloader (no chip erase). `--pio` hands over to PlatformIO (`pio run -t upload`), which
builds the same sources (platformio.ini). Also exports `bench_avr` (wristctl bench avr).
"""
from __future__ import annotations

import json
import shlex
import shutil
import subprocess
from pathlib import Path

import click

from .pil import AVR_HEX, REPO, PilError, bench_avr, build_avr

__all__ = ["flash", "bench_avr", "avrdude_command", "bench_avr_command"]


def avrdude_command(port: str, hex_path: Path | str = AVR_HEX, baud: int = 115200) -> list[str]:
    """The avrdude command line for the Mega's bootloader."""
    return ["avrdude", "-p", "atmega2560", "-c", "wiring", "-P", str(port), "-b", str(baud), "-D",
            "-U", f"flash:w:{hex_path}:i"]


@click.command("flash")
@click.option("--port", "-p", default="/dev/ttyACM0", show_default=True, help="serial port of the Mega")
@click.option("--hex", "hex_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help=f"image to write [default: build it, {AVR_HEX.relative_to(REPO)}]")
@click.option("--baud", default=115200, show_default=True, help="bootloader baud rate")
@click.option("--dry-run", is_flag=True, help="print the command, do not run it")
@click.option("--pio", "use_pio", is_flag=True, help="use PlatformIO: pio run -t upload")
def flash(port: str, hex_path: Path | None, baud: int, dry_run: bool, use_pio: bool) -> None:
    """Write the firmware to an Arduino Mega 2560 (avrdude, wiring/stk500v2 bootloader)."""
    if use_pio:
        cmd = ["pio", "run", "-e", "megaatmega2560", "-t", "upload", "--upload-port", port]
        if dry_run:
            click.echo(shlex.join(cmd))
            return
        if shutil.which("pio") is None:
            raise click.ClickException("pio not found: install PlatformIO, or flash without --pio")
        raise SystemExit(subprocess.call(cmd, cwd=REPO))
    if hex_path is None:
        hex_path = AVR_HEX
        if not dry_run:
            try:
                build_avr()
            except PilError as e:
                raise click.ClickException(str(e)) from e
    cmd = avrdude_command(port, hex_path, baud)
    if dry_run:
        click.echo(shlex.join(cmd))
        return
    if not Path(hex_path).exists():
        raise click.ClickException(f"{hex_path} does not exist")
    if shutil.which("avrdude") is None:
        raise click.ClickException("avrdude not found (Debian: apt-get install avrdude)")
    raise SystemExit(subprocess.call(cmd))


@click.command("avr")
@click.option("--json", "as_json", is_flag=True, help="one JSON object on stdout")
def bench_avr_command(as_json: bool) -> None:
    """Cycle-exact budgets of the AVR image in the PIL twin (simavr)."""
    try:
        out = bench_avr()
    except PilError as e:
        raise click.ClickException(str(e)) from e
    if as_json:
        click.echo(json.dumps(out))
        return
    for k, v in out.items():
        if k not in ("step_rate_levels", "budgets", "dm542"):
            click.echo(f"{k:32s} {v}")
