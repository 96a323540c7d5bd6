"""The AVR image's build id, as compiler flags: platformio.ini's build_flags run this (a `!` line,
which PlatformIO runs and firmware/avr/pio_env.py runs the same way for the Makefile).

    -DWRIST_BUILD_ID=0x<the first 8 hex digits of the git commit> -DWRIST_BUILD_FLAGS=<bit 0: dirty>

`dirty`: the files the image is built from (firmware/, protocol/, platformio.ini) differ from that
commit, or have files it does not hold. Without git (a tarball): 0 and 0. The device reports both in
its hello (`wristctl hello`: "build 1a2b3c4d dirty").
"""
from __future__ import annotations

import os
import subprocess

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SOURCES = ("firmware", "protocol", "platformio.ini")


def _git(*args: str) -> str | None:
    try:
        r = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return r.stdout if r.returncode == 0 else None


def build_id() -> tuple[int, int]:
    head = _git("rev-parse", "--verify", "HEAD")
    if not head or len(head.strip()) < 8:
        return 0, 0
    status = _git("status", "--porcelain", "--", *SOURCES)
    return int(head.strip()[:8], 16), int(status is None or status.strip() != "")


if __name__ == "__main__":
    bid, flags = build_id()
    print(f"-DWRIST_BUILD_ID=0x{bid:08x}UL -DWRIST_BUILD_FLAGS={flags}")
