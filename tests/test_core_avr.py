"""The firmware core compiles for the ATmega2560 with zero warnings; avr-size is reported."""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("avr-g++") is None, reason="avr-g++ not installed (scripts/setup.sh installs it)")
def test_core_builds_for_the_avr_without_warnings(tmp_path):
    p = subprocess.run(["make", "-C", str(ROOT / "firmware"), "core-avr", f"BUILD={tmp_path}"],
                       capture_output=True, text=True, timeout=240)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    assert "warning" not in out.lower(), out
    m = re.search(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+\S*core-check\.elf", out, re.M)
    assert m, out
    text, data, bss = map(int, m.groups())
    assert text + data <= 64 * 1024  # of 256 KiB flash
    assert data + bss <= 2048  # of 8 KiB RAM: the tables stay in flash
