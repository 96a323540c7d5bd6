"""A native library that is missing or older than its C++ sources is said in one line, whichever
command needed it, rather than a traceback or the old firmware run silently."""
from __future__ import annotations

import os
import shutil

import pytest
from click.testing import CliRunner

from wristctl import pil, sil
from wristctl.cli import main


@pytest.fixture
def no_library(monkeypatch):
    def missing():
        raise sil.NativeLibraryError("the native library _wristsim is not built in host/wristctl: run scripts/setup.sh")

    monkeypatch.setattr(sil, "_LIB", None)
    monkeypatch.setattr(sil, "library_path", missing)


@pytest.mark.parametrize("args", [["sim", "--no-save"], ["hello", "--port", "sim"], ["run", "--port", "sim", "--yes"],
                                  ["params", "get", "smc.lam"], ["bench", "sil"]])
def test_a_missing_native_library_is_one_line(no_library, args):
    """hello, run and params on --port sim said it in a traceback (their virtual device's), bench sil in its own."""
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), (r.exception, r.output)
    assert "Error: the native library _wristsim is not built" in r.output and "Traceback" not in r.output, r.output


def test_a_missing_avr_toolchain_in_bench_avr_is_one_line(monkeypatch):
    def no_toolchain():
        raise pil.PilError("avr-g++ not found (Debian: gcc-avr avr-libc binutils-avr)")

    monkeypatch.setattr(pil, "bench_avr", no_toolchain)
    r = CliRunner().invoke(main, ["bench", "avr", "--json"])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), (r.exception, r.output)
    assert "Error: avr-g++ not found (Debian: gcc-avr" in r.output


def _checkout(tmp_path):
    (tmp_path / "setup.py").write_text("")
    for f in ("firmware/core/law.cpp", "firmware/core/law.h", "firmware/native/native_device.cpp", "sim/plant.cpp",
              "firmware/avr/uart.cpp", "host/wristctl/_wristsim.so"):
        (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / f).write_text("")
        os.utime(tmp_path / f, (1000, 1000))
    return tmp_path, tmp_path / "host/wristctl/_wristsim.so"


def test_stale_sources_are_the_native_librarys_own_newer_than_it(tmp_path):
    root, library = _checkout(tmp_path)
    assert sil.stale_sources(library, root) == []
    os.utime(root / "firmware/core/law.h", (2000, 2000))
    os.utime(root / "sim/plant.cpp", (3000, 3000))
    os.utime(root / "firmware/avr/uart.cpp", (4000, 4000))  # (the AVR's board layer is not in the library)
    assert sil.stale_sources(library, root) == [root / "sim/plant.cpp", root / "firmware/core/law.h"]
    (root / "setup.py").unlink()  # (not a checkout: an installed package has no sources to compare with)
    assert sil.stale_sources(library, root) == []


def test_loading_a_stale_library_says_so_and_how_to_rebuild(tmp_path, monkeypatch, capsys):
    """An edit to the firmware core ran, on `wristctl sim` and `--port sim`, the firmware as it was
    before it, with nothing said (`--port pil` rebuilds the AVR image itself)."""
    old = tmp_path / sil.library_path().name
    shutil.copy(sil.library_path(), old)
    os.utime(old, (1000, 1000))  # (built long before the sources were last changed)
    monkeypatch.setattr(sil, "_LIB", None)
    monkeypatch.setattr(sil, "library_path", lambda: old)
    sil.lib()
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"wristctl: warning: the native library {old.name} is older than "), err
    assert err[0].endswith("rebuild it: .venv/bin/pip install -e . --no-deps (or make setup)"), err


def test_a_fresh_library_loads_without_a_word(monkeypatch, capsys):
    monkeypatch.setattr(sil, "_LIB", None)
    monkeypatch.setattr(sil, "stale_sources", lambda library, root: [])
    sil.lib()
    assert capsys.readouterr().err == ""
