"""`wristctl bench twins`: the two twins of the device against each other. The same trajectories
through `wristctl run` on the virtual device (`--port sim`, the native firmware build) and on the
AVR image in simavr (`--port pil`), several runs each (both run in real time, so their figures
move from run to run), and how far the AVR's are from the virtual device's.

Slow (a run is 10-20 s of wall time): a benchmark, never a test."""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
from typing import Any

TRAJECTORIES = ("ulnar-30", "flexion-30", "circle")
KEYS = ("rmse_rad", "settling_time_s", "peak_force_n", "steady_state_error_rad")


def one_run(port: str, trajectory: str, timeout_s: float = 300.0) -> dict[str, Any]:
    """`wristctl run --port PORT --trajectory T --json --no-save` in a process of its own: its JSON
    line, or {"status": <why it failed>}."""
    cmd = [sys.executable, "-c", "from wristctl.cli import main; main()", "run", "--port", port,
           "--trajectory", trajectory, "--json", "--no-save"]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"status": f"no result within {timeout_s:.0f} s"}
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if lines:
        return json.loads(lines[-1])
    tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
    return {"status": tail[:200]}


def summarize(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean, min and max of each metric over the runs that ended ok, and the others' statuses."""
    ok = [r for r in runs if r.get("status") == "ok"]
    out: dict[str, Any] = {"runs": len(runs), "ok": len(ok),
                           "failed": [r.get("status") for r in runs if r.get("status") != "ok"]}
    for k in KEYS:
        v = [r[k] for r in ok if isinstance(r.get(k), (int, float))]
        if v:
            out[k] = {"mean": statistics.fmean(v), "min": min(v), "max": max(v)}
    return out


def compare(sim: dict[str, Any], pil: dict[str, Any]) -> dict[str, Any]:
    """pil's mean over sim's mean, per metric."""
    out: dict[str, Any] = {}
    for k in ("rmse_rad", "settling_time_s", "peak_force_n"):
        if k in sim and k in pil and sim[k]["mean"]:
            out[f"{k}_ratio"] = pil[k]["mean"] / sim[k]["mean"]
    return out


def bench_twins(pil_runs: int = 4, sim_runs: int = 1, trajectories: tuple[str, ...] = TRAJECTORIES) -> dict[str, Any]:
    from . import pil

    pil.build_avr()
    pil.build_pil()
    out: dict[str, Any] = {"source": "wristctl run, --port sim and --port pil, ideal camera, real time",
                           "pil_runs": pil_runs, "sim_runs": sim_runs}
    for t in trajectories:
        sim_runs_out = [one_run("sim", t) for _ in range(sim_runs)]
        pil_runs_out = [one_run("pil", t) for _ in range(pil_runs)]
        s, p = summarize(sim_runs_out), summarize(pil_runs_out)
        row: dict[str, Any] = {"sim": s, "pil": p, **compare(s, p)}
        if "rmse_rad" in s:  # the acceptance, for one run: within 10 % of --port sim
            lim = 1.10 * s["rmse_rad"]["mean"]
            rm = [r["rmse_rad"] for r in pil_runs_out if r.get("status") == "ok"]
            row["pil_runs_within_10pct_rmse"] = sum(1 for v in rm if v <= lim)
        out[t] = row
    return out
