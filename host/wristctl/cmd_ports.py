"""`wristctl ports`: the serial ports of this machine, and which of them look like a Mega."""
from __future__ import annotations

import json

import click

# USB ids of the boards this firmware runs on (the Mega 2560's own, and the usual clone bridges)
MEGA_IDS = {(0x2341, 0x0042): "Arduino Mega 2560", (0x2341, 0x0010): "Arduino Mega 2560",
            (0x2A03, 0x0042): "Arduino Mega 2560 (arduino.org)"}
CLONE_BRIDGES = {(0x1A86, 0x7523): "CH340 (many Mega clones)", (0x0403, 0x6001): "FTDI FT232R",
                 (0x10C4, 0xEA60): "CP210x"}


def describe(port) -> dict:
    """One port as `wristctl ports --json` lists it (`port`: a pyserial ListPortInfo)."""
    ids = (port.vid, port.pid) if port.vid is not None else None
    board = MEGA_IDS.get(ids) if ids else None
    bridge = CLONE_BRIDGES.get(ids) if ids else None
    return {"port": port.device, "description": port.description, "hwid": port.hwid,
            "usb_id": f"{port.vid:04x}:{port.pid:04x}" if ids else None, "serial_number": port.serial_number,
            "board": board, "maybe": None if board else bridge}


def list_ports(include_all: bool = False) -> list[dict]:
    from serial.tools import list_ports as lp

    found = [describe(p) for p in lp.comports()]
    # (a Linux box lists every legacy /dev/ttyS* UART with no USB id: noise unless asked for)
    return found if include_all else [p for p in found if p["usb_id"]]


@click.command("ports", epilog="""\b
Examples:
  wristctl ports                      # USB serial ports; a Mega 2560 is named by its USB id
  wristctl ports --all --json         # every port pyserial sees, one JSON list
  wristctl hello --port /dev/ttyACM0  # then ask the one you found who it is
""")
@click.option("--all", "include_all", is_flag=True, help="also the ports with no USB id (legacy /dev/ttyS*)")
@click.option("--json", "as_json", is_flag=True, help="one JSON list on stdout")
def ports(include_all, as_json):
    """List serial ports and say which look like an Arduino Mega 2560."""
    found = list_ports(include_all)
    if as_json:
        click.echo(json.dumps(found))
        return
    if not found:
        click.echo("no USB serial port found (is the Mega plugged in? `wristctl ports --all` lists every port)")
        return
    for p in found:
        what = p["board"] or (f"maybe a Mega: {p['maybe']}" if p["maybe"] else p["description"])
        click.echo(f"{p['port']:<16} {p['usb_id'] or '-':<10} {what}")
    megas = [p["port"] for p in found if p["board"]]
    if len(megas) == 1:
        click.echo(f"next: wristctl hello --port {megas[0]}")
