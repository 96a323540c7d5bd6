"""The native device gives the same bits as a baseline commit's (the device's per-tick work is
optimised for the AVR, its values must not change): tests/native/device_scenarios.cpp builds
against firmware/core of this tree and of BASELINE, runs randomised scenarios (irregular target
spacing, gaps over 2^19 us, stop/restart, faults, skipped ticks, all controllers) with
background() never, always or at random, and the hashes of every tick's reference, controller
output, steps, state and transmitted bytes must agree."""
from __future__ import annotations

import shutil
import subprocess
import tarfile
import io
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HARNESS = ROOT / "tests" / "native" / "device_scenarios.cpp"
# The device before its per-tick rework (reference carried tick to tick, background segments);
# its values are the reference. Move it only when values change on purpose.
BASELINE = "f48ec90"  # (f48ec90: the prediction with the law's model force; d2a8fcb: the smc law's two-scale 16-bit errors; 5e125dd: the reference's third word is m acc (ff), the device_scenarios hash with it; 0723d18: the smc law's state w = ki z; 8e41ed3: its narrower products; before: 46853e1, then 49e1dc6: the estimator's 16 x 16 products; dee03ed: the protocol
# hash, from tx_dropped's new doc, in the hello bytes; 911e521: the estimator's delivered force;
# 08a2883: protocol 2's hello_reply, its only change: with the hello's reply left out of the hash,
# 911e521 and 08a2883 agree on all 3 x 120 scenarios)
SCENARIOS = 120


def _build(core: Path, out: Path) -> Path:
    exe = out / "device_scenarios"
    srcs = sorted(str(p) for p in core.glob("*.cpp"))
    subprocess.run(["g++", "-O2", "-std=c++14", f"-I{core}", str(HARNESS), *srcs, "-o", str(exe)], check=True,
                   capture_output=True, timeout=300)
    return exe


def _baseline_core(tmp: Path) -> Path | None:
    if shutil.which("git") is None:
        return None
    r = subprocess.run(["git", "-C", str(ROOT), "archive", BASELINE, "firmware/core"], capture_output=True)
    if r.returncode != 0:
        return None
    with tarfile.open(fileobj=io.BytesIO(r.stdout)) as t:
        t.extractall(tmp)
    return tmp / "firmware" / "core"


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    if shutil.which("g++") is None:
        pytest.skip("needs g++")
    base = tmp_path_factory.mktemp("base")
    core = _baseline_core(base)
    if core is None:
        pytest.skip(f"baseline commit {BASELINE} not available (shallow clone?)")
    now = tmp_path_factory.mktemp("now")
    return _build(core, base), _build(ROOT / "firmware" / "core", now)


@pytest.mark.parametrize("bg", [0, 1, 2])
def test_same_bits_as_the_baseline(builds, bg):
    base, now = builds
    run = lambda exe: subprocess.run([str(exe), "0", str(SCENARIOS), str(bg)], capture_output=True, text=True,
                                     check=True, timeout=300).stdout.splitlines()
    a, b = run(base), run(now)
    assert len(a) == len(b) == SCENARIOS
    diff = [(x, y) for x, y in zip(a, b) if x != y]
    assert not diff, f"{len(diff)} scenarios differ, e.g. {diff[:3]} (device_scenarios dump SEED shows one)"


def test_background_changes_no_value(builds):
    """background() after every tick and frame or never: the same (BG 2 draws from the scenario's
    generator, so its scenarios are other ones)."""
    _, now = builds
    outs = [subprocess.run([str(now), "1000", "40", str(bg)], capture_output=True, text=True, check=True,
                           timeout=300).stdout for bg in (0, 1)]
    assert outs[0] == outs[1]
