"""The AVR-vs-host check programs' shared steps (tests/test_avr_*.py, tests/test_stepper.py): a
program built by g++ and run on the host, the same sources built by avr-g++ for the ATmega2560
and run cycle by cycle in simavr (its UART output on stdout/stderr)."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "firmware" / "core"
CHECK_IO = ROOT / "tests" / "native"  # check_io.h: the programs' output, end and generators

needs_avr = pytest.mark.skipif(shutil.which("avr-g++") is None or shutil.which("simavr") is None,
                               reason="needs gcc-avr and simavr")


def build_host(sources: list, out: Path, flags: tuple = ("-O2",)) -> Path:
    """Build `sources` with g++ (-I firmware/core, tests/native) into `out`; returns `out`."""
    subprocess.run(["g++", "-std=c++14", *flags, "-I", str(CORE), "-I", str(CHECK_IO), *map(str, sources), "-o", str(out)], check=True)
    return out


def core_sources() -> list[Path]:
    """Every core source: what a native program linking the whole firmware core needs."""
    return sorted(CORE.glob("*.cpp"))


def run_host(sources: list, out: Path, flags: tuple = ("-O2",)) -> str:
    """build_host, then run the program and return its stdout."""
    return subprocess.run([str(build_host(sources, out, flags))], capture_output=True, text=True, check=True).stdout


def run_avr(sources: list, elf: Path, flags: tuple = ("-std=gnu++14", "-Os"), timeout: float = 600) -> str:
    """Build `sources` with avr-g++ for the ATmega2560 into `elf`, run it in simavr at 16 MHz,
    return what it printed (stdout and stderr: simavr's UART log goes to either)."""
    subprocess.run(["avr-g++", "-mmcu=atmega2560", "-DF_CPU=16000000UL", *flags, "-I", str(CORE), "-I", str(CHECK_IO),
                    *map(str, sources), "-o", str(elf)], check=True)
    r = subprocess.run(["simavr", "-m", "atmega2560", "-f", "16000000", str(elf)], capture_output=True, text=True,
                       timeout=timeout)
    return r.stdout + r.stderr


def image_flags() -> list[str]:
    """The AVR image's own compiler flags (platformio.ini's build_flags, as firmware/avr/Makefile
    reads them), its include paths made absolute, and -Wl,--gc-sections as the image links."""
    sys.path.insert(0, str(ROOT / "firmware" / "avr"))
    try:
        import pio_env
    finally:
        sys.path.pop(0)
    return [f.replace("-I", "-I" + str(ROOT) + "/", 1) if f.startswith("-I") else f for f in pio_env.flags()] + \
        ["-Wl,--gc-sections"]
