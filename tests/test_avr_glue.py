"""The control tick's own assembly helpers give the same bits on the ATmega2560 as their portable
C++ (tests/native/glue_check.cpp), built with the image's own flags and run in simavr: the program
runs each case through the helper (on the AVR its assembly) and its _c reference from the same
inputs and counts the cases whose outputs differ, over random and extreme inputs; the checksums of
both must be the host's (where the helper is the C++). And act_steps's assembly gives the host's
checksum with parameters beyond the defaults (tests/native/steps_params_check.cpp). And the tick's
estimate phase (Controller::estimate: on the AVR est_tick's assembly) gives estimate_c's bits
(tests/native/estimate_check.cpp)."""
from __future__ import annotations

import re

from avr_check import CORE, ROOT, image_flags, needs_avr, run_avr, run_host  # tests/avr_check.py

SRC = ROOT / "tests" / "native" / "glue_check.cpp"
# est_predict_from calls the estimator; deliver2's constants are actuation.cpp's (act_derive_limits)
CORE_SOURCES = ["estimator.cpp", "estimator_avr.cpp", "actuation.cpp", "lookup.cpp"]

pytestmark = needs_avr


def test_avr_tick_glue_matches_the_host_bit_for_bit(tmp_path):
    host = re.findall(r"^[0-9a-f]{8}$", run_host([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "host"), re.M)
    assert len(host) == 3 and host[0] == host[1] and host[2] == "00000000", host
    out = run_avr([SRC, *[CORE / s for s in CORE_SOURCES]], tmp_path / "glue_check.elf", image_flags())
    got = re.findall(r"[0-9a-f]{8}", out)
    # the assembly's checksum, the C++'s (both the host's) and no case that differs
    assert got[:3] == [host[0], host[0], "00000000"], out


def test_avr_steps_match_the_host_with_any_parameters(tmp_path):
    src = [ROOT / "tests" / "native" / "steps_params_check.cpp", CORE / "lookup.cpp", CORE / "actuation.cpp"]
    host = re.findall(r"^[0-9a-f]{8}$", run_host(src, tmp_path / "host"), re.M)
    assert len(host) == 1, host
    got = re.findall(r"[0-9a-f]{8}", run_avr(src, tmp_path / "steps_params_check.elf", image_flags()))
    assert got[:1] == host, (got, host)


def test_avr_estimate_matches_the_host_bit_for_bit(tmp_path):
    src = [ROOT / "tests" / "native" / "estimate_check.cpp",
           *[CORE / s for s in ("lookup.cpp", "estimator.cpp", "estimator_avr.cpp", "control.cpp", "control_avr.cpp",
                                "actuation.cpp", "controller.cpp")]]
    host = re.findall(r"^[0-9a-f]{8}$", run_host(src, tmp_path / "host"), re.M)
    assert len(host) == 3 and host[0] == host[1] and host[2] == "00000000", host
    got = re.findall(r"[0-9a-f]{8}", run_avr(src, tmp_path / "estimate_check.elf", image_flags()))
    # estimate's checksum, estimate_c's (both the host's) and no case that differs
    assert got[:3] == [host[0], host[0], "00000000"], got
