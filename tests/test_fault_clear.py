"""What `wristctl estop --clear` and a run that ends in a fault tell the user: what was cleared,
why a clear is refused and how to get out, and what a Mega's reset on open does to a fault."""
from __future__ import annotations

import json
import threading

import pytest
from click.testing import CliRunner

pytest.importorskip("serial")
vdev = pytest.importorskip("wristctl.vdev")
from wristctl.cmd_device import estop, watchdogs_note  # noqa: E402
from wristctl.link.client import _describe_nack  # noqa: E402
from wristctl.link import messages  # noqa: E402

FAULT_BITS = messages.TABLE["flags"]["fault"]["bits"]


@pytest.fixture
def vdev_with_a_bad_parameter_block():
    """A virtual device that booted from a corrupt EEPROM block: defaults, params_default latched."""
    v = vdev.VirtualDevice()
    v.dev.eeprom_write(0, b"\x00")  # (not the block's magic, and not blank either)
    v.dev.reset()
    assert v.dev.faults == 1 << FAULT_BITS["params_default"] and v.dev.state == "idle"
    serving = threading.Thread(target=v.serve, daemon=True)
    serving.start()
    try:
        yield v
    finally:
        v.stop()
        serving.join(5)
        v.close()


def test_estop_clear_says_it_cleared_the_params_default_warning(vdev_with_a_bad_parameter_block):
    v = vdev_with_a_bad_parameter_block
    r = CliRunner().invoke(estop, ["--port", v.port, "--clear"])
    assert r.exit_code == 0, r.output
    assert r.output.strip() == "cleared params_default, a warning (state idle)"  # (it said: no fault was latched)
    assert v.dev.faults == 0
    r = CliRunner().invoke(estop, ["--port", v.port, "--clear", "--json"])
    assert json.loads(r.output) == {"port": v.port, "cleared": False, "state_before": "idle", "faults_before": []}


def test_a_refused_clear_says_what_persists_and_how_out():
    # (the device's nack names the faults whose cause persists; only angle_limit's can)
    msg = _describe_nack("clear_fault", "bad_state", 1 << FAULT_BITS["angle_limit"], {"mask": 0xFFFF})
    assert "the cause of angle_limit persists" in msg and "limit.angle_max" in msg
    assert "estop --clear" not in msg  # (it told the user to run the command that was just refused)


def test_on_a_mega_the_next_open_resets_the_fault_away():
    mega = watchdogs_note("/dev/ttyACM0", {})
    assert "opens /dev/ttyACM0 again: that open resets the board" in mega and "estop --clear" not in mega
    pty = watchdogs_note("/dev/pts/5", {})
    assert "wristctl hello --port /dev/pts/5 shows the fault" in pty and "estop --clear --port /dev/pts/5" in pty
