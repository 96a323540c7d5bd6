"""The C++ side of the protocol: it compiles cleanly for the host and the AVR, needs no
floating point, heap or C++ runtime, and agrees with the Python codec on random messages."""
from __future__ import annotations

import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "native"))
import protocol_harness as native  # noqa: E402

from wristctl.link import messages  # noqa: E402

SOURCES = [native.CORE / "frame.cpp", native.HERE / "avr_all.cpp"]
AVR_FLAGS = ["-mmcu=atmega2560", "-Os", "-std=gnu++14", "-fno-exceptions", "-fno-rtti", "-fno-threadsafe-statics"]
FORBIDDEN = re.compile(r"__(add|sub|mul|div|fix|fixuns|float|floatun|cmp|lt|gt|eq|ne|le|ge|unord)[sd]f|malloc|free\b|_Znw|_Zna|_Zdl|_Zda|__cxa")


def _compile(cmd: list[str], out: Path, src: Path) -> Path:
    r = subprocess.run([*cmd, *native.WARN, "-I", str(native.CORE), "-I", str(native.HERE), "-c", str(src),
                        "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)} {src.name}:\n{r.stderr}"
    return out


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: p.name)
def test_compiles_clean_with_host_gpp(tmp_path, src):
    _compile(["g++", "-std=c++14", "-fno-exceptions", "-fno-rtti"], tmp_path / "x.o", src)


@pytest.mark.skipif(shutil.which("avr-g++") is None, reason="avr-g++ not installed (Debian gcc-avr)")
@pytest.mark.parametrize("src", SOURCES, ids=lambda p: p.name)
def test_compiles_clean_with_avr_gpp(tmp_path, src):
    obj = _compile(["avr-g++", *AVR_FLAGS], tmp_path / "x.o", src)
    undefined = subprocess.run(["avr-nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
    bad = [ln for ln in undefined.split() if FORBIDDEN.search(ln)]
    assert not bad, f"{src.name} on the AVR pulls in {bad}"
    if src.name == "frame.cpp":
        assert undefined.split() == [], undefined  # the framing layer is self-contained


def test_random_messages_agree_between_codecs():
    rng = random.Random(11)
    names = [s.name for s in messages.specs()]
    cases = []
    for _ in range(3000):
        name = rng.choice(names)
        raw = native.random_raw(name, rng)
        cases.append((name, rng.randrange(256), raw))
    wires = [messages.encode_raw(n, seq, **raw) for n, seq, raw in cases]
    rows = [(messages.spec(n).id, seq, native.flatten_raw(n, raw)) for n, seq, raw in cases]
    assert native.encode(rows) == wires
    frames, counters = native.decode(b"".join(wires), "both")
    assert counters["frames_ok"] == len(cases) == sum(counters.values())
    for (name, seq, raw), (i, s, _, tokens) in zip(cases, frames):
        assert (i, s) == (messages.spec(name).id, seq)
        assert tokens == [name, *map(str, native.flatten_raw(name, raw))]


def test_cpp_refuses_an_array_count_out_of_range():
    tid = messages.spec("targets").id
    assert native.encode([(tid, 0, [0, 0, 0]), (tid, 0, [0, 0, 14] + [0] * 28)]) == [None, None]


def test_direction_filter():
    h2m = messages.encode("arm", 1)
    m2h = messages.encode("ack", 2, req_seq=1, req_id=7, target_free=0)
    _, c = native.decode(h2m + m2h, "host->mcu")
    assert (c["frames_ok"], c["unknown_id"]) == (1, 1)
    _, c = native.decode(h2m + m2h, "mcu->host")
    assert (c["frames_ok"], c["unknown_id"]) == (1, 1)
