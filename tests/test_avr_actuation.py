"""act_tensions and act_steps give the same bits on the ATmega2560 as on the host over random and
extreme inputs (tests/native/actuation_check.cpp: a checksum of every output), built with the image's
own flags and run in simavr; and the host's checksum is the pinned one.

The AVR's speed/acceleration limiter, spool targets and tendon grid coordinates are inline
assembly: this keeps them equal to the portable C++ beside them on inputs no scripted run reaches
(saturating differences, INT32_MIN angles, limits changed between ticks)."""
from __future__ import annotations

import re

import pytest

from avr_check import CORE, ROOT, image_flags, needs_avr, run_avr, run_host  # tests/avr_check.py
SRC = ROOT / "tests" / "native" / "actuation_check.cpp"
CORE_SOURCES = ["lookup.cpp", "actuation.cpp"]

# Move only when the actuation's values change on purpose (and say why in the commit).
PINNED = "fa2236e7"  # (c4862195 before act_delivered joined the checksum)

pytestmark = needs_avr


@pytest.fixture(scope="module")
def host_checksum(tmp_path_factory) -> str:
    return run_host([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path_factory.mktemp("act") / "host").strip()


def test_host_checksum_is_the_pinned_one(host_checksum):
    assert re.fullmatch(r"[0-9a-f]{8}", host_checksum)
    assert host_checksum == PINNED, "the actuation's values changed: if on purpose, pin the new checksum"


def test_avr_actuation_matches_the_host_bit_for_bit(host_checksum, tmp_path):
    out = run_avr([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "actuation_check.elf",
                  image_flags())
    got = re.findall(r"[0-9a-f]{8}", out)
    assert got, out
    assert got[0] == host_checksum
