"""`wristctl params get|set|save|load`: the firmware's parameters (protocol/messages.toml
[[param]]) in RAM and in EEPROM, on any `--port` the device commands take."""
from __future__ import annotations

import json
from contextlib import contextmanager

import click

from .cli_types import load_config_or_exit
from .cmd_device import TWIN_PORTS, _open, _port_option
from .link import params as P
from .link.client import Client, DeviceError


def _params_config_option(f):
    return click.option("--config", "config_path", default=None, metavar="PATH",
                        help="wrist config (TOML file or shipped name): --port sim builds its virtual device from it, "
                             "and the device's config hash is checked against it (--force talks to it anyway)")(f)


@contextmanager
def _device(port, baud, force, config_path):
    """The device of a params command, closed after it; with --config, one whose config hash matches
    it (sim: built from it). A refusal by the device is one line."""
    if config_path is None:
        c = _open(port, baud, force)
    else:
        c = _open(port, baud, force, load_config_or_exit(config_path), config_file=config_path)
    try:
        yield c
    except DeviceError as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        c.close()


def _throwaway_note(c: Client, port: str) -> None:
    if c.twin is not None:
        keep = ("start one with `wristctl vdev` and use its port" if port == "sim" else
                "use a device that stays: `wristctl vdev` (the native build) or a flashed Mega")
        click.echo(f"note: --port {port} started a {TWIN_PORTS.get(port, 'twin')} for this command only, and it is "
                   f"gone with it; to keep parameters across commands {keep}", err=True)


@click.group("params", epilog="""\b
Examples:
  wristctl params get --port /dev/ttyACM0                 # every parameter, with its unit
  wristctl params get --port /dev/ttyACM0 smc.lam smc.ki --json
  wristctl params set --port /dev/ttyACM0 smc.lam=25 limit.angle_max=0.7
  wristctl params save --port /dev/ttyACM0                # keep them in EEPROM
  wristctl params load --port /dev/ttyACM0 --defaults     # back to the built-in defaults
""")
def params():
    """Read, change and save the firmware's parameters (protocol/messages.toml [[param]])."""


@params.command("get", epilog="""\b
Examples:
  wristctl params get --port /dev/ttyACM0                 # every parameter, with its unit
  wristctl params get --port /dev/ttyACM0 smc.lam smc.ki --json
""")
@_port_option
@click.argument("names", nargs=-1)
@click.option("--json", "as_json", is_flag=True)
@_params_config_option
def params_get(port, baud, force, config_path, names, as_json):
    """Print parameters (all when no NAME is given)."""
    try:  # (names checked before the port opens: a typo is a usage error, as it is for params set)
        sel = [P.param(n) for n in names] if names else list(P.PARAMS.values())
    except P.ParamError as exc:
        raise click.BadParameter(str(exc), param_hint="NAME") from None
    with _device(port, baud, force, config_path) as c:
        out = {p.name: c.get_param(p.name) for p in sel}
    if as_json:
        click.echo(json.dumps(out))
        return
    for p in sel:
        click.echo(f"{p.name:<32} {out[p.name]:>14.6g} {p.unit}")


@params.command("set", epilog="""\b
Examples:
  wristctl params set --port /dev/ttyACM0 smc.lam=25 limit.angle_max=0.7 --save   # checked first: all or none
  wristctl params set --port /dev/pts/5 smc.lam=25      # RAM only: a Mega forgets it when the next command's open resets it
  wristctl params set --port /dev/pts/5 pid.kp=20       # a `wristctl vdev` (--port sim forgets them)
  wristctl params save --port /dev/pts/5                # a vdev's set values kept (a Mega resets on open: set --save)
""")
@_port_option
@click.argument("assignments", nargs=-1, required=True)
@click.option("--save", is_flag=True, help="then write them to EEPROM on the same connection (a Mega that resets "
                                           "when the next command opens its port keeps them; docs/real-wrist.md)")
@click.option("--json", "as_json", is_flag=True, help="one JSON object on stdout (for scripts)")
@_params_config_option
def params_set(port, baud, force, config_path, assignments, save, as_json):
    """Set parameters in RAM: NAME=VALUE ... (wristctl params save writes them to EEPROM)."""
    # every value checked before any is sent (names, numbers, ranges): all or none of them
    todo = []
    for a in assignments:
        k, eq, v = a.partition("=")
        k = k.strip()
        if not eq:
            raise click.BadParameter(f"{a!r} is not NAME=VALUE")
        try:
            x = float(v)
            P.param(k).to_raw(x)
        except ValueError as exc:  # (ParamError is one)
            raise click.BadParameter(str(exc) if isinstance(exc, P.ParamError) else f"{k} = {v!r}: not a number") from None
        todo.append((k, x))
    with _device(port, baud, force, config_path) as c:
        done = []
        try:
            held = {}
            for k, x in todo:
                c.set_param(k, x)
                done.append(k)
                held[k] = c.get_param(k)  # (as the device holds it: its resolution)
                if not as_json:
                    click.echo(f"{k} = {held[k]:g}")
            if save:
                c.command("param_save")
            if as_json:
                click.echo(json.dumps({"port": port, "set": held, "saved": save, "throwaway": c.twin is not None}))
            elif save:
                click.echo("saved")
            _throwaway_note(c, port)
        except (P.ParamError, DeviceError, ValueError) as exc:
            applied = f" ({', '.join(done)} set before it)" if done else " (none set)"
            raise click.ClickException(f"{exc}{applied}") from None


@params.command("save", epilog="""\b
Examples:
  wristctl params save --port /dev/ttyACM0                # the RAM parameters to EEPROM
  wristctl params load --port /dev/ttyACM0                # what a reset does: back from EEPROM
""")
@_port_option
@click.option("--json", "as_json", is_flag=True, help="one JSON object on stdout (for scripts)")
@_params_config_option
def params_save(port, baud, force, config_path, as_json):
    """Write the parameters to EEPROM (versioned, CRC-checked, verified by read-back)."""
    with _device(port, baud, force, config_path) as c:
        c.command("param_save")
        click.echo(json.dumps({"port": port, "saved": True, "throwaway": c.twin is not None}) if as_json else "saved")
        _throwaway_note(c, port)


@params.command("load", epilog="""\b
Examples:
  wristctl params load --port /dev/ttyACM0                # undo unsaved changes: the EEPROM block
  wristctl params load --port /dev/ttyACM0 --defaults     # the built-in defaults, until the next reset
  wristctl params load --port /dev/ttyACM0 --defaults --save   # and into EEPROM: kept
""")
@_port_option
@click.option("--defaults", is_flag=True, help="the built-in defaults instead of the EEPROM block")
@click.option("--save", is_flag=True, help="then write them to EEPROM on the same connection (see params set --save)")
@click.option("--json", "as_json", is_flag=True, help="one JSON object on stdout (for scripts)")
@_params_config_option
def params_load(port, baud, force, config_path, defaults, save, as_json):
    """Replace the RAM parameters from EEPROM (or the built-in defaults)."""
    source = "defaults" if defaults else "eeprom"
    with _device(port, baud, force, config_path) as c:
        c.command("param_load", source=source)
        if save:
            c.command("param_save")
        click.echo(json.dumps({"port": port, "loaded": source, "saved": save, "throwaway": c.twin is not None})
                   if as_json else "loaded " + ("defaults" if defaults else "from EEPROM") + (", saved" if save else ""))
        _throwaway_note(c, port)
