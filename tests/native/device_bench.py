"""Cycles of wrist::Device's own work on the AVR, with no overruns: builds
tests/native/device_bench_avr.cpp with the image's core objects (build/avr, `make -C firmware/avr`
first) and runs it in the PIL harness, functions timed by program counter.

    python tests/native/device_bench.py [--json]

Prints each timed function (calls, min, median, max cycles) and device_own = device_tick minus
controller_tick, reference_at and telemetry_queue (per tick, medians and maxima)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "host"))

from wristctl import pil  # noqa: E402

TIMED = {"wrist::Device::tick(": "device_tick", "wrist::Controller::tick(": "controller_tick",
         "wrist::Device::reference_at(": "reference_at", "wrist::Device::segment_at(": "segment_at",
         "wrist::Device::segment_tick(": "segment_tick", "wrist::Device::compute_segment(": "compute_segment",
         "wrist::Device::background(": "background", "wrist::Device::queue_telemetry(": "telemetry_queue",
         "wrist::Device::encode_telemetry(": "telemetry", "wrist::Device::on_frame(": "on_frame",
         "wrist::Device::reference_new(": "reference_new", "wrist::Device::check_output(": "check_output", "wrist::Device::segment_start(": "segment_start",
         "wrist::Device::check_watchdogs(": "check_watchdogs", "wrist::Device::output_ok(": "output_ok"}


def build() -> Path:
    pil.build_avr()
    pil.build_pil()
    out = ROOT / "build" / "device-bench"
    out.mkdir(parents=True, exist_ok=True)
    flags = subprocess.run([sys.executable, "firmware/avr/pio_env.py", "flags"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    flags = [f.replace("-I", f"-I{ROOT}/", 1) if f.startswith("-I") else f for f in flags]
    elf = out / "device-bench.elf"
    # the image's core objects, from the one source list (platformio.ini through pio_env.py)
    srcs = subprocess.run([sys.executable, "firmware/avr/pio_env.py", "sources"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.split()
    objs = [str(ROOT / "build" / "avr" / "obj" / Path(src).with_suffix(".o")) for src in srcs
            if src.startswith("firmware/core/")]
    subprocess.run(["avr-g++", "-mmcu=atmega2560", "-DF_CPU=16000000UL", *flags,
                    str(ROOT / "tests" / "native" / "device_bench_avr.cpp"), *objs, "-Wl,--gc-sections",
                    "-o", str(elf)], check=True)
    return elf


def run(elf: Path) -> dict:
    addr: dict[str, int] = {}
    nm = subprocess.run(["avr-nm", "-C", str(elf)], capture_output=True, text=True, check=True).stdout
    for ln in nm.splitlines():
        parts = ln.split(" ", 2)
        if len(parts) == 3 and parts[1] in "TtWw":
            for prefix, key in TIMED.items():
                if parts[2].startswith(prefix) and key not in addr:
                    addr[key] = int(parts[0], 16)
    args = [str(pil.PIL_EXE), "--ms", "2600", "--no-stdin"]
    for key, a in list(addr.items())[:pil.MEASURE_MAX]:
        args += ["--measure", f"{key}={a:#x}"]
    r = subprocess.run(args + [str(elf)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    final = next(json.loads(ln) for ln in reversed(r.stdout.splitlines()) if '"final"' in ln)
    f = final["functions"]
    res = {k: v for k, v in f.items() if v.get("calls")}
    sub = [k for k in ("controller_tick", "reference_at", "telemetry_queue") if k in res]
    if "device_tick" in res:
        for stat in ("median", "max"):
            res.setdefault("device_own", {})[stat] = res["device_tick"][stat] - sum(res[k][stat] for k in sub)
    return res


if __name__ == "__main__":
    res = run(build())
    if "--json" in sys.argv:
        print(json.dumps(res))
    else:
        for k, v in sorted(res.items()):
            print(f"{k:16s} {v}")
