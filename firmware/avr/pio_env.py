"""Reads the AVR build's sources and flags from platformio.ini, for firmware/avr/Makefile.

    python3 pio_env.py sources   -> the source files, relative to the repository
    python3 pio_env.py flags     -> the compiler flags
The list lives once, in platformio.ini ([env:megaatmega2560] build_src_filter / build_flags).
It is read as PlatformIO reads it (platformio/project/config.py, platformio/fs.py
match_src_files): `;` and `#` start comments, a pattern naming a directory takes every file
under it, `**` recurses, only source files count, and the sources come sorted, the order pio
compiles and links them in (tests/test_avr_build.py compares this with PlatformIO's own code).
"""
from __future__ import annotations

import configparser
import glob
import os
import re
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
ENV = "env:megaatmega2560"
# PlatformIO's SRC_BUILD_EXT (platformio/builder/tools/piobuild.py): what it compiles
BUILD_EXTS = ("c", "cc", "cpp", "cxx", "c++", "S", "spp", "SPP", "sx", "s", "asm", "ASM")


def load(root: str = ROOT) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(inline_comment_prefixes=("#", ";"))
    with open(os.path.join(root, "platformio.ini"), encoding="utf-8") as f:
        cp.read_file(f)
    return cp


def _values(cp: configparser.ConfigParser, option: str) -> list[str]:
    """A multi-line option's values, one a line, without comment lines (as pio's parse_multi_values)."""
    return [v.strip() for v in cp.get(ENV, option, fallback="").splitlines()
            if v.strip() and not v.strip().startswith((";", "#"))]


def _matches(src_dir: str, pattern: str) -> set[str]:
    found: set[str] = set()
    for p in glob.glob(os.path.join(glob.escape(src_dir), pattern), recursive=True):
        if os.path.isdir(p):
            found |= {os.path.join(d, f) for d, _, files in os.walk(p, followlinks=True) for f in files}
        else:
            found.add(p)
    return {p for p in found if p.endswith(tuple("." + e for e in BUILD_EXTS))}


def sources(cp: configparser.ConfigParser | None = None, root: str = ROOT) -> list[str]:
    cp = cp or load(root)
    src_dir = os.path.join(root, cp.get("platformio", "src_dir", fallback="src"))
    chosen: set[str] = set()
    for sign, pattern in re.findall(r"([+-])<([^>]+)>", " ".join(_values(cp, "build_src_filter"))):
        found = _matches(src_dir, pattern)
        chosen = chosen | found if sign == "+" else chosen - found
    return sorted(os.path.relpath(p, root) for p in chosen)


def flags(cp: configparser.ConfigParser | None = None, root: str = ROOT) -> list[str]:
    """The build flags; a value starting with `!` is a command whose output they take, run in the
    project's folder (as PlatformIO's builder runs it: the build id, firmware/avr/build_id.py)."""
    cp = cp or load(root)
    out: list[str] = []
    for v in _values(cp, "build_flags"):
        if v.startswith("!"):
            r = subprocess.run(v[1:], shell=True, cwd=root, capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit(f"platformio.ini's build_flags: `{v[1:]}` failed (exit {r.returncode}): {r.stderr.strip()}")
            v = r.stdout
        out += v.split()
    return out


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else ""
    if what == "sources":
        print(" ".join(sources()))
    elif what == "flags":
        print(" ".join(flags()))
    else:
        sys.exit("usage: pio_env.py sources|flags")
