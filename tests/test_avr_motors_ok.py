"""Device::output_ok's motors check (firmware/core/device_util.h motors_ok) gives the same results on
the ATmega2560, where it is assembly, as the portable C++ (motors_ok_c) on the host and on the AVR,
over random and extreme inputs (tests/native/motors_check.cpp), built with the image's own flags and
run in simavr."""
from __future__ import annotations

import re

from avr_check import ROOT, image_flags, needs_avr, run_avr, run_host  # tests/avr_check.py

SRC = ROOT / "tests" / "native" / "motors_check.cpp"

pytestmark = needs_avr


def test_avr_motors_ok_matches_the_cpp(tmp_path):
    host = re.findall(r"[0-9a-f]{8}", run_host([SRC], tmp_path / "host"))
    assert len(host) == 2 and host[1] == "00000000", host
    out = run_avr([SRC], tmp_path / "motors_check.elf", image_flags())
    got = re.findall(r"[0-9a-f]{8}", out)
    assert got[:2] == host, out
