"""Coverage-guided fuzzing of the firmware frame parser (tests/fuzz/fuzz_frame.cpp) with
libFuzzer, ASan and UBSan, for a bounded time, seeded from tests/fuzz/corpus/. A crash or a
broken invariant (the target traps) fails the test. Set WRISTCTL_FUZZ_SECONDS to fuzz longer."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FUZZ = REPO / "tests" / "fuzz"
CLANG = next((c for c in ("clang++-14", "clang++") if shutil.which(c)), None)


@pytest.mark.skipif(CLANG is None, reason="clang++ not installed (Debian clang provides libFuzzer)")
def test_fuzz_frame_parser(tmp_path):
    exe = tmp_path / "fuzz_frame"
    build = subprocess.run(
        [CLANG, "-std=c++14", "-g", "-O1", "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=undefined",
         "-I", str(REPO / "firmware/core"), "-I", str(REPO / "tests/native"),
         str(FUZZ / "fuzz_frame.cpp"), str(REPO / "firmware/core/frame.cpp"), "-o", str(exe)],
        capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    seconds = int(os.environ.get("WRISTCTL_FUZZ_SECONDS", "15"))
    new_units = tmp_path / "new"  # libFuzzer writes new inputs to its first directory: keep the repo clean
    new_units.mkdir()
    run = subprocess.run(
        [str(exe), f"-max_total_time={seconds}", "-max_len=512", "-print_final_stats=1", "-close_fd_mask=1",
         f"-artifact_prefix={tmp_path}/", str(new_units), str(FUZZ / "corpus")],
        capture_output=True, text=True, timeout=seconds + 60)
    log = run.stderr
    assert run.returncode == 0, f"fuzzer found a failure (artifacts in {tmp_path}):\n{log[-4000:]}"
    execs = int(re.search(r"stat::number_of_executed_units:\s*(\d+)", log).group(1))
    assert execs > 1000, log[-2000:]
