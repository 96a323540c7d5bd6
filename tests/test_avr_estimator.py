"""The estimator's prediction and correction give the same bits on the ATmega2560 as on the host
(tests/native/estimator_check.cpp), built with the image's own flags and run in simavr. On the AVR
est_predict and est_correct are assembly (firmware/core/estimator_avr.cpp): the program runs each
case through them and through the portable C++ (est_predict_c, est_correct_c) from the same state
and counts the cases whose state words differ, over random and extreme states, parameters, ages and
innovations (saturation, fine and coarse innovations, frac = 0, the history's wrap, the bias clamp,
a negative force_max) and a closed loop; the checksums of both must be the host's."""
from __future__ import annotations

import re

from avr_check import CORE, ROOT, image_flags, needs_avr, run_avr, run_host  # tests/avr_check.py

SRC = ROOT / "tests" / "native" / "estimator_check.cpp"
CORE_SOURCES = ["estimator.cpp", "estimator_avr.cpp"]

pytestmark = needs_avr


def test_avr_estimator_matches_the_host_bit_for_bit(tmp_path):
    host = re.findall(r"^[0-9a-f]{8}$", run_host([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "host"),
                      re.M)
    assert len(host) == 3 and host[0] == host[1] and host[2] == "00000000", host
    out = run_avr([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "estimator_check.elf", image_flags())
    got = re.findall(r"[0-9a-f]{8}", out)
    # the assembly's checksum, the C++'s (both the host's) and no case that differs
    assert got[:3] == [host[0], host[0], "00000000"], out
