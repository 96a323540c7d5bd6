"""Reads the AVR build's sources and flags from platformio.ini, for firmware/avr/Makefile.

    python3 pio_env.py sources   -> the source files, relative to the repository
    python3 pio_env.py flags     -> the compiler flags
The list lives once, in platformio.ini ([env:megaatmega2560] build_src_filter / build_flags).
"""
from __future__ import annotations

import configparser
import glob
import os
import re
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
ENV = "env:megaatmega2560"


def load() -> configparser.ConfigParser:
    cp = configparser.ConfigParser(inline_comment_prefixes=(";",))
    with open(os.path.join(ROOT, "platformio.ini"), encoding="utf-8") as f:
        cp.read_file(f)
    return cp


def sources(cp: configparser.ConfigParser | None = None) -> list[str]:
    cp = cp or load()
    src_dir = cp.get("platformio", "src_dir", fallback="src")
    chosen: list[str] = []
    for sign, pattern in re.findall(r"([+-])<([^>]*)>", cp.get(ENV, "build_src_filter")):
        matches = sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, src_dir, pattern))
                         if os.path.isfile(p))
        if pattern == "*":
            matches = []
        if sign == "+":
            chosen += [m for m in matches if m not in chosen]
        else:
            chosen = [c for c in chosen if c not in matches]
    return chosen


def flags(cp: configparser.ConfigParser | None = None) -> list[str]:
    cp = cp or load()
    return cp.get(ENV, "build_flags").split()


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else ""
    if what == "sources":
        print(" ".join(sources()))
    elif what == "flags":
        print(" ".join(flags()))
    else:
        sys.exit("usage: pio_env.py sources|flags")
