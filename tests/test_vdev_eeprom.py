"""`wristctl vdev --eeprom FILE`: the virtual device keeps its EEPROM in a file, as a Mega keeps its
own, so the parameters `params save` wrote are there at its next start (they were lost with it)."""
from __future__ import annotations

import json
import threading

import pytest
from click.testing import CliRunner

pytest.importorskip("serial")
vdev = pytest.importorskip("wristctl.vdev")
from wristctl.cli import main  # noqa: E402
from wristctl.link import messages  # noqa: E402

FAULT_BITS = messages.TABLE["flags"]["fault"]["bits"]


class Served:
    def __init__(self, path):
        self.v = vdev.VirtualDevice(eeprom_path=path)
        self._t = threading.Thread(target=self.v.serve, daemon=True)

    def __enter__(self):
        self._t.start()
        return self.v

    def __exit__(self, *exc):
        self.v.stop()
        self._t.join(5)
        self.v.close()


def _param(port: str, name: str) -> float:
    r = CliRunner().invoke(main, ["params", "get", "--port", port, name, "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)[name]


def test_saved_parameters_are_there_at_the_next_start(tmp_path):
    eep = tmp_path / "bench.eep"
    with Served(eep) as v:
        default = _param(v.port, "smc.lam")
        r = CliRunner().invoke(main, ["params", "set", "--port", v.port, "smc.lam=21", "--save"])
        assert r.exit_code == 0, r.output
        size = len(v.dev.eeprom())
    assert eep.stat().st_size == size and not (tmp_path / "bench.eep.tmp").exists()
    with Served(eep) as v:
        assert _param(v.port, "smc.lam") == pytest.approx(21.0, rel=1e-3) and v.dev.faults == 0
    with Served(tmp_path / "other.eep") as v:  # (another file: a fresh EEPROM, the defaults)
        assert _param(v.port, "smc.lam") == pytest.approx(default)
        assert not (tmp_path / "other.eep").exists()  # (nothing saved, nothing written)


def test_a_corrupt_image_boots_with_the_defaults_and_says_so(tmp_path):
    eep = tmp_path / "bad.eep"
    size = len(vdev.NativeDevice().eeprom())
    eep.write_bytes(b"\x00" * size)  # (the right size, no valid block: what a damaged EEPROM gives)
    with Served(eep) as v:
        assert v.dev.faults == 1 << FAULT_BITS["params_default"] and v.dev.state == "idle"


def test_a_file_that_is_not_an_eeprom_image_is_one_line(tmp_path):
    eep = tmp_path / "notes.txt"
    eep.write_text("not an image")
    r = CliRunner().invoke(main, ["vdev", "--eeprom", str(eep), "--duration", "0.01"])
    assert r.exit_code == 1 and f"--eeprom {eep}: 12 bytes, not an EEPROM image of this device" in r.output, r.output
