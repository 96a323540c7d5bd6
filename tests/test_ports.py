"""`wristctl ports`: a Mega is named by its USB id; legacy UARTs only when asked for."""
from __future__ import annotations

import json

from click.testing import CliRunner
from serial.tools import list_ports
from serial.tools.list_ports_common import ListPortInfo

from wristctl.cli import main


def _port(device, vid=None, pid=None, description="n/a"):
    p = ListPortInfo(device)
    p.vid, p.pid, p.description = vid, pid, description
    if vid is not None:
        p.hwid = f"USB VID:PID={vid:04X}:{pid:04X}"
    return p


def test_ports_names_a_mega_and_a_clone_bridge(monkeypatch):
    fake = [_port("/dev/ttyS0"), _port("/dev/ttyACM0", 0x2341, 0x0042, "Mega 2560"),
            _port("/dev/ttyUSB0", 0x1A86, 0x7523, "USB Serial")]
    monkeypatch.setattr(list_ports, "comports", lambda: fake)
    r = CliRunner().invoke(main, ["ports"])
    assert r.exit_code == 0, r.output
    assert "/dev/ttyACM0" in r.output and "2341:0042  Arduino Mega 2560" in r.output
    assert "maybe a Mega: CH340" in r.output and "/dev/ttyS0" not in r.output
    assert "next: wristctl hello --port /dev/ttyACM0" in r.output
    r = CliRunner().invoke(main, ["ports", "--all", "--json"])
    got = {p["port"]: p for p in json.loads(r.output)}
    assert set(got) == {"/dev/ttyS0", "/dev/ttyACM0", "/dev/ttyUSB0"}
    assert got["/dev/ttyACM0"]["board"] == "Arduino Mega 2560" and got["/dev/ttyS0"]["usb_id"] is None


def test_ports_with_none_says_what_to_check(monkeypatch):
    monkeypatch.setattr(list_ports, "comports", lambda: [_port("/dev/ttyS0")])
    r = CliRunner().invoke(main, ["ports"])
    assert r.exit_code == 0 and "no USB serial port found" in r.output and "--all" in r.output
    assert json.loads(CliRunner().invoke(main, ["ports", "--json"]).output) == []
