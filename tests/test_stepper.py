"""firmware/core/stepper.*: the step-timing planner, natively (tests/native_stepper)."""
from __future__ import annotations

import functools
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from avr_check import CHECK_IO, needs_avr, run_avr  # tests/avr_check.py

REPO = Path(__file__).resolve().parents[1]
CORE = REPO / "firmware" / "core"
HERE = Path(__file__).resolve().parent / "native_stepper"
OUT = REPO / "build" / "native_stepper"
STRICT = ["-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion", "-Wsign-conversion",
          "-Wdouble-promotion", "-Werror"]

pytestmark = pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")


@functools.lru_cache(maxsize=None)
def program() -> Path:
    OUT.mkdir(parents=True, exist_ok=True)
    obj = OUT / "stepper.o"
    # The planner itself under the core's strict warning set; the test program more leniently.
    subprocess.run(["g++", "-std=c++14", "-O2", *STRICT, "-I", str(CORE), "-c",
                    str(CORE / "stepper.cpp"), "-o", str(obj)], check=True)
    exe = OUT / "test_stepper"
    subprocess.run(["g++", "-std=c++14", "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(CORE),
                    str(HERE / "test_stepper.cpp"), str(obj), "-o", str(exe)], check=True)
    return exe


def run(name: str) -> dict:
    r = subprocess.run([str(program()), name], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip(), r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert r.returncode == 0 and out["ok"], out
    return out


def test_exact_division():
    run("udiv")


def test_point_to_point_reaches_target_without_overshoot():
    out = run("point_to_point")
    assert out["max_dv_q16"] <= out["a_q16"]          # |dv| <= a every window
    assert out["min_gap_same"] >= 128                  # STEP high 4 us + low 4 us at 16 MHz


def test_tracks_a_moving_target_with_small_lag():
    out = run("tracking")
    assert out["max_err_steps"] <= 12
    assert out["reversals"] == 20                       # one per half period, no dithering
    assert out["min_gap_rev"] >= 64 + 400              # STEP high + 25 us DIR slack


def test_random_targets_keep_every_invariant():
    out = run("fuzz")
    assert out["edges"] > 1_000_000
    assert out["min_gap_rev"] >= 64 + 400 and out["min_gap_same"] >= 128


def test_top_speed_pulse_rate():
    assert 49_000 <= run("top_speed")["rate_steps_s"] <= 50_100


def test_speed_capped_by_pulse_spacing():
    run("spacing_cap")


def test_edge_times_match_ideal_crossings():
    assert run("edge_times")["max_err_ticks"] <= 16


def test_firmware_loop_plans_what_plan_plans():
    """main.cpp's loop (limits set once per change, at_rest_on/rest/plan_moving) == plan()."""
    assert run("split_api")["segments"] > 100_000


def test_timing_honours_dm542():
    """make_timing() at 16 MHz / 1 kHz: STEP high >= 2.5 us, DIR setup >= 5 us (in ticks)."""
    src = (CORE / "stepper.h").read_text()
    assert "kStepHighMinNs = 2500" in src and "kDirSetupMinNs = 5000" in src


CHECK = HERE / "stepper_check.cpp"
# stepper_check's digests as the planner computed them before its AVR speed-ups (main at
# 6a9ed22, natively): the planner must keep returning exactly these bits.
DIGEST_HOST_20000 = "926d18f2"
DIGEST_40 = "49c0047f"


def _host_check(nseq: int) -> str:
    OUT.mkdir(parents=True, exist_ok=True)
    exe = OUT / "stepper_check"
    inputs = (CHECK, CORE / "stepper.cpp", CORE / "stepper.h", CHECK_IO / "check_io.h")
    if not exe.exists() or exe.stat().st_mtime < max(f.stat().st_mtime for f in inputs):
        subprocess.run(["g++", "-std=c++14", "-O2", *STRICT, "-I", str(CORE), "-I", str(CHECK_IO), str(CHECK), "-o",
                        str(exe)], check=True)
    r = subprocess.run([str(exe), str(nseq)], capture_output=True, text=True, timeout=60, check=True)
    return r.stdout.strip()


def test_bit_identical_to_the_reference_planner():
    """20,000 random and adversarial sequences (and udiv_q16's operands): the same digest as before."""
    assert _host_check(20000) == DIGEST_HOST_20000


@needs_avr
def test_avr_asm_paths_match_the_host(tmp_path):
    """The AVR build (asm udiv_q16, products) returns the host's bits, in simavr."""
    assert _host_check(40) == DIGEST_40
    out = run_avr([CHECK], tmp_path / "stepper_check.elf",
                  ("-std=gnu++14", "-Os", "-Wall", "-Wextra", "-Werror", "-DNSEQ=40"), timeout=120)
    assert "helpers differ" not in out
    assert DIGEST_40 in out, out[-500:]


@needs_avr
def test_avr_plan_moving_matches_plan_moving_c_call_by_call(tmp_path):
    """plan_moving's assembly (the AVR's) against plan_moving_c on a copy of the planner, every call of
    stepper_check's split sequences (300: about 51,000 calls; a wrong rounding of the target's lead
    in the assembly changed one of them), the same segment and the same planner state, byte for byte."""
    out = run_avr([CHECK], tmp_path / "stepper_check_c.elf",
                  ("-std=gnu++14", "-Os", "-Wall", "-Wextra", "-Werror", "-DNSEQ=300", "-DCHECK_C"), timeout=600)
    m = re.search(r"([0-9a-f]{8}) ([0-9a-f]{8})", out)
    assert m, out[-500:]
    calls, differ = int(m.group(1), 16), int(m.group(2), 16)
    assert calls > 40000 and differ == 0, (calls, differ)
