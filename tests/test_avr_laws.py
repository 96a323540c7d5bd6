"""The control laws give the same bits on the ATmega2560 as on the host (tests/native/law_check.cpp:
one checksum per parameter set over small and large errors, holding and raw extremes), built with
the image's own flags and run cycle by cycle in simavr. The AVR's smc and paper laws are assembly
for the default parameters, the C++ otherwise: this keeps the assembly equal to the C++ and its
jumps to the C++ (the other parameter sets) intact."""
from __future__ import annotations

import re

from avr_check import CORE, ROOT, image_flags, needs_avr, run_avr, run_host  # tests/avr_check.py

SRC = ROOT / "tests" / "native" / "law_check.cpp"
CORE_SOURCES = ["lookup.cpp", "control.cpp", "control_avr.cpp"]

pytestmark = needs_avr


def test_avr_laws_match_the_host_bit_for_bit(tmp_path):
    host = re.findall(r"[0-9a-f]{8}", run_host([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "host"))
    assert len(host) == 4 and len(set(host)) == 4, host
    out = run_avr([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "law_check.elf", image_flags())
    assert re.findall(r"[0-9a-f]{8}", out)[:4] == host, out
