"""Build and drive tests/native/harness.cpp (the C++ codec) for the protocol tests."""
from __future__ import annotations

import atexit
import functools
import shutil
import subprocess
import tempfile
from pathlib import Path

from wristctl.link import messages

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
CORE = REPO / "firmware" / "core"
WARN = ["-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion", "-Wsign-conversion",
        "-Wdouble-promotion", "-Werror"]
COUNTERS = ("frames_ok", "bad_cobs", "bad_length", "bad_crc", "overflow", "unknown_id")
ACCEPT = {"host->mcu": "h2m", "mcu->host": "m2h", "both": "both"}


@functools.lru_cache(maxsize=None)
def build_dir() -> Path:
    d = Path(tempfile.mkdtemp(prefix="wristctl-proto-"))
    atexit.register(shutil.rmtree, d, ignore_errors=True)
    return d


@functools.lru_cache(maxsize=None)
def harness() -> Path:
    if shutil.which("g++") is None:
        raise RuntimeError("g++ not found: the native protocol tests need it")
    exe = build_dir() / "harness"
    subprocess.run(["g++", "-std=c++14", "-O2", *WARN, "-I", str(CORE), "-I", str(HERE),
                    str(HERE / "harness.cpp"), str(CORE / "frame.cpp"), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return exe


def _run(args: list[str], data: bytes) -> str:
    r = subprocess.run([str(harness()), *args], input=data, capture_output=True, check=True)
    return r.stdout.decode()


def _counters(line: str) -> dict[str, int]:
    parts = line.split()
    assert parts[0] == "C", line
    return dict(zip(COUNTERS, map(int, parts[1:])))


def decode(data: bytes, accept: str = "both") -> tuple[list[tuple[int, int, int, list[str]]], dict[str, int]]:
    """Frames (id, seq, crc, dump tokens) and counters of the C++ parser over data."""
    lines = _run(["decode", ACCEPT[accept]], data).splitlines()
    frames = []
    for ln in lines[:-1]:
        tag, i, s, c, *rest = ln.split()
        assert tag == "F", ln
        frames.append((int(i), int(s), int(c), rest))
    return frames, _counters(lines[-1])


def count(data: bytes, accept: str = "both") -> dict[str, int]:
    return _counters(_run(["count", ACCEPT[accept]], data).strip())


def crc(data: bytes) -> int:
    return int(_run(["crc"], data).strip(), 16)


def encode(rows: list[tuple[int, int, list[int]]]) -> list[bytes | None]:
    """C++ frames from (id, seq, flat raw values); None where the C++ side refused."""
    text = "".join(f"{i} {s} {' '.join(map(str, v))}\n" for i, s, v in rows).encode()
    return [None if ln == "ERR" else bytes.fromhex(ln) for ln in _run(["encode"], text).splitlines()]


def flatten_raw(name: str, raw: dict) -> list[int]:
    """The flat value order of proto_dump_gen.h: fixed fields (arrays element-wise), then a
    variable array's count and its elements."""
    s = messages.spec(name)
    out: list[int] = []
    for f in s.fields:
        out += list(raw[f.name]) if f.array else [raw[f.name]]
    if s.var_name:
        out.append(len(raw[s.var_name]))
        for item in raw[s.var_name]:
            out += list(item)
    return out


def random_raw(name: str, rng) -> dict:
    """Random raw field values of a message (enums from their known values), for tests."""
    s = messages.spec(name)

    def one(f):
        if f.enum:
            return rng.choice(list(messages.enum_values(f.enum).values()))
        lo, hi = f.raw_range
        return rng.choice((lo, hi, 0, rng.randint(lo, hi)))

    out = {f.name: [one(f) for _ in range(f.count)] if f.array else one(f) for f in s.fields}
    if s.var_name:
        n = rng.randint(s.var_min, s.var_max)
        out[s.var_name] = [tuple(one(f) for f in s.var_fields) for _ in range(n)]
    return out
