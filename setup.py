"""Build of wristctl's native library (the rest of the package is described by pyproject.toml).

The firmware core (firmware/core), its native board layer (firmware/native) and the simulator
(sim/: plant, lockstep SIL runner, C ABI) are compiled with the host compiler into one shared
library, host/wristctl/_wristsim*.so, which wristctl.sil loads with ctypes. It is an ordinary
setuptools Extension, so `pip install -e .` (scripts/setup.sh) builds it; no manual step.
"""
from __future__ import annotations

from glob import glob
from pathlib import Path

from setuptools import Extension, setup

ROOT = Path(__file__).resolve().parent
WARNINGS = ["-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion", "-Wsign-conversion", "-Wdouble-promotion"]


def _sources() -> list[str]:
    out: list[str] = []
    for pattern in ("firmware/core/*.cpp", "firmware/native/*.cpp", "sim/*.cpp"):
        out += sorted(glob(pattern, root_dir=ROOT))
    return out


setup(
    ext_modules=[
        Extension(
            "wristctl._wristsim",
            sources=_sources(),
            include_dirs=["firmware/core", "sim"],
            depends=sorted(glob("firmware/core/*.h", root_dir=ROOT) + glob("sim/*.h", root_dir=ROOT)),
            language="c++",
            # Python's own CFLAGS come first and bring -fwrapv: the firmware core is written for, and
            # checked against, standard C++ as avr-g++ compiles it, so it is undone. errno is never
            # read (-fno-math-errno), and link-time optimisation inlines the tick's calls across
            # files. With them the SIL engine is back above its 10,000x (wristctl bench sil).
            extra_compile_args=["-O2", "-fno-wrapv", "-fno-math-errno", "-flto=auto", "-std=c++14",
                                "-fvisibility=hidden", *WARNINGS],
            extra_link_args=["-O2", "-flto=auto"],
        )
    ]
)
