"""`wristctl flash`: write the AVR image to an Arduino Mega 2560 through its bootloader.

The Mega's stk500v2 bootloader is avrdude's "wiring" programmer at 115200 baud; -D keeps the
bootloader (no chip erase). `--pio` hands over to PlatformIO (`pio run -t upload`), which
builds the same sources (platformio.ini).
"""
from __future__ import annotations

import shlex
import shutil
import subprocess
from pathlib import Path

import click

from .pil import AVR_HEX, REPO, PilError, build_avr

__all__ = ["flash", "avrdude_command"]


def avrdude_command(port: str, hex_path: Path | str = AVR_HEX, baud: int = 115200) -> list[str]:
    """The avrdude command line for the Mega's bootloader."""
    return ["avrdude", "-p", "atmega2560", "-c", "wiring", "-P", str(port), "-b", str(baud), "-D",
            "-U", f"flash:w:{hex_path}:i"]


# A Mega 2560 takes about 25 s to write at 115200 baud; avrdude can wait forever on a port that
# opened but has no bootloader behind it.
AVRDUDE_TIMEOUT_S = 120.0


def check_hex(path: Path) -> None:
    """An Intel HEX image: a file whose first record starts with ':'."""
    try:
        with open(path, "rb") as f:
            head = f.read(1)
    except OSError as exc:
        raise click.ClickException(f"--hex {path}: {exc.strerror or exc}") from None
    if head != b":":
        raise click.ClickException(f"--hex {path} is not an Intel HEX image (build one with `make avr`)")


@click.command("flash", epilog="""\b
Examples:
  wristctl flash --port /dev/ttyACM0             # build build/avr/wristctl.hex and write it
  wristctl flash --dry-run                       # print the avrdude command only
  wristctl flash --hex my.hex --port /dev/ttyUSB0
  wristctl flash --pio --port /dev/ttyACM0       # through PlatformIO (pio run -t upload)
""")
@click.option("--port", "-p", default="/dev/ttyACM0", show_default=True, help="serial port of the Mega")
@click.option("--hex", "hex_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help=f"image to write [default: build it, {AVR_HEX.relative_to(REPO)}]")
@click.option("--baud", default=115200, show_default=True, help="bootloader baud rate")
@click.option("--dry-run", is_flag=True, help="print the command, do not run it")
@click.option("--pio", "use_pio", is_flag=True, help="use PlatformIO: pio run -t upload")
@click.pass_context
def flash(ctx: click.Context, port: str, hex_path: Path | None, baud: int, dry_run: bool, use_pio: bool) -> None:
    """Write the firmware to an Arduino Mega 2560 (avrdude, wiring/stk500v2 bootloader)."""
    if use_pio:
        # (pio builds and writes its own image at platformio.ini's upload_speed: both would be ignored)
        given = [opt for opt, name in (("--hex", "hex_path"), ("--baud", "baud"))
                 if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE]
        if given:
            raise click.UsageError(f"{' and '.join(given)} {'do' if len(given) > 1 else 'does'} not apply to --pio: pio "
                                   "builds its own image and writes it at platformio.ini's upload_speed (flash without "
                                   "--pio to write a given image)")
        cmd = ["pio", "run", "-e", "megaatmega2560", "-t", "upload", "--upload-port", port]
        if dry_run:
            click.echo(shlex.join(cmd))
            return
        if shutil.which("pio") is None:
            raise click.ClickException("pio not found: install PlatformIO, or flash without --pio")
        rc = subprocess.call(cmd, cwd=REPO)
        if rc != 0:
            raise click.ClickException(write_failed("pio run -t upload", rc, port))
        return
    if hex_path is not None:
        check_hex(hex_path)
    cmd = avrdude_command(port, hex_path or AVR_HEX, baud)
    if dry_run:
        click.echo(shlex.join(cmd))
        return
    check_port_and_avrdude(port)  # (before the build: both are known in a moment, the build takes a while)
    if hex_path is None:
        try:
            build_avr()
        except PilError as e:
            raise click.ClickException(str(e)) from e
        check_hex(AVR_HEX)
    run_avrdude(cmd, port)


def check_port_and_avrdude(port: str) -> None:
    if not Path(port).exists():
        raise click.ClickException(f"port {port} does not exist: is the Mega plugged in? (ls /dev/ttyACM* /dev/ttyUSB*)")
    if shutil.which("avrdude") is None:
        raise click.ClickException("avrdude not found (Debian: apt-get install avrdude)")


def run_avrdude(cmd: list[str], port: str) -> None:
    try:
        rc = subprocess.run(cmd, timeout=AVRDUDE_TIMEOUT_S).returncode
    except subprocess.TimeoutExpired:
        raise click.ClickException(f"avrdude did not finish within {AVRDUDE_TIMEOUT_S:g} s on {port}: no bootloader "
                                   "answering there? (press the Mega's reset button, check the port)") from None
    if rc != 0:
        raise click.ClickException(write_failed("avrdude", rc, port))


def write_failed(tool: str, rc: int, port: str) -> str:
    """What to check when avrdude or pio's upload (avrdude too) exits with an error."""
    return (f"{tool} failed (exit {rc}) on {port}, its messages above: is it the Mega's port (wristctl ports)? "
            "Close any program holding it (a wristctl run, a serial monitor), press the Mega's reset button and try "
            "again (the bootloader stays: a write that failed part way is redone by flashing again)")

