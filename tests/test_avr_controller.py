"""Controller::tick gives the same bits on the ATmega2560 as on the host, over a scripted closed
loop of every law (tests/native/controller_check.cpp: a checksum of every output of every tick),
built with the image's own flags (platformio.ini) and run cycle by cycle in simavr; and the host's
checksum is the pinned one, so a change of the controller's numerics is always on purpose.

The AVR paths of the core (inline assembly, byte-wise shifts) are rewritten for speed: this is
what keeps them equal to the portable C++ they replace."""
from __future__ import annotations

import re

import pytest

from avr_check import CORE, ROOT, image_flags, needs_avr, run_avr, run_host  # tests/avr_check.py
SRC = ROOT / "tests" / "native" / "controller_check.cpp"
CORE_SOURCES = ["lookup.cpp", "estimator.cpp", "estimator_avr.cpp", "control.cpp", "control_avr.cpp", "actuation.cpp", "controller.cpp"]

# Move only when the controller's values change on purpose (and say why in the commit).
PINNED = "64779173"  # (838edfb0 before the prediction took the law's model force k theta + c theta'; 4c7dcc27 before the smc law's two-scale 16-bit errors; c6aee170 before the smc law's state w = ki z; 22e6f0b3 before the smc law's narrower products; fbfc14a0 before the estimator predicted with the delivered force)

pytestmark = needs_avr


@pytest.fixture(scope="module")
def host_checksum(tmp_path_factory) -> str:
    return run_host([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path_factory.mktemp("ctl") / "host").strip()


def test_host_checksum_is_the_pinned_one(host_checksum):
    assert re.fullmatch(r"[0-9a-f]{8}", host_checksum)
    assert host_checksum == PINNED, "the controller's values changed: if on purpose, pin the new checksum"


def test_avr_controller_matches_the_host_bit_for_bit(host_checksum, tmp_path):
    out = run_avr([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "controller_check.elf",
                  image_flags())
    got = re.findall(r"[0-9a-f]{8}", out)
    assert got, out
    assert got[0] == host_checksum
