"""The tuning objective: mean over scenarios of RMSE + w * chattering (the paper's PSO minimised
output error and chattering), each scenario a SIL run of the firmware's own code."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..config import GAIN_SCHEMA, WristConfig
from ..sim.plant import PlantOptions
from ..sweep import Job, Sweeper

# Gains that are tuned, per controller (the rest keep the config's value), and default bounds.
TUNED: dict[str, dict[str, tuple[float, float]]] = {
    "smc-paper": {"p1": (0.1, 200.0), "p2": (0.1, 10.0), "p3": (0.1, 200.0)},
    "smc-sgn": {"p1": (0.1, 200.0), "p2": (0.1, 10.0), "p3": (0.1, 200.0)},
    # inside the firmware's fixed-point formats (K<8> for kp and ki, K<10> for kd: wristctl.firmware.tables)
    "pid": {"kp": (0.5, 127.0), "ki": (0.5, 127.0), "kd": (0.05, 31.0)},
}


def tuned_gains(controller: str) -> dict[str, tuple[float, float]]:
    if controller in TUNED:
        return dict(TUNED[controller])
    # a controller without a hand-made entry: every gain of its schema, 0 .. 5 x its default
    # (within the schema's range: smc's lam stops at 127, what the firmware's format holds)
    out = {}
    for k, spec in GAIN_SCHEMA[controller].items():
        hi = 5 * spec.default if spec.default else 100.0
        hi = min(hi, spec.hi) if spec.hi is not None else hi
        out[k] = (spec.lo if spec.lo is not None else 0.0, hi)
    return out


@dataclass(frozen=True)
class Scenario:
    trajectory: str = "ulnar-30"
    plant: PlantOptions = field(default_factory=PlantOptions)
    camera: str = "ideal"

    def label(self) -> str:
        parts = [self.trajectory]
        if self.plant.stiffness_scale != 1.0:
            parts.append(f"stiffness x{self.plant.stiffness_scale:g}")
        if self.plant.payload_kg:
            parts.append(f"payload {self.plant.payload_kg:g} kg")
        if self.camera != "ideal":
            parts.append(f"camera {self.camera}")
        return ", ".join(parts)


@dataclass
class Objective:
    cfg: WristConfig
    controller: str
    names: Sequence[str]
    scenarios: Sequence[Scenario]
    chatter_weight: float = 1e-3
    engine: str = "firmware"
    sweeper: Sweeper | None = None
    evaluations: int = 0
    first_error: str | None = None  # the first failed run's message (why a cost is infinite)

    def jobs(self, x: np.ndarray) -> list[Job]:
        return [
            Job(trajectory=s.trajectory, controller=self.controller, gains=dict(zip(self.names, map(float, row))),
                plant=s.plant, camera=s.camera, engine=self.engine)
            for row in np.atleast_2d(x) for s in self.scenarios
        ]

    def cost_of(self, results: list[dict]) -> float:
        c = [r["rmse_rad"] + self.chatter_weight * r["chattering"] for r in results]
        return float(np.mean(c)) if all(math.isfinite(v) for v in c) else math.inf

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x)
        sweeper = self.sweeper or Sweeper(self.cfg, workers=1)
        results = sweeper.run(self.jobs(x))
        if self.first_error is None:
            self.first_error = next((r["failed"] for r in results if r.get("failed")), None)
        k = len(self.scenarios)
        self.evaluations += len(x)
        return np.array([self.cost_of(results[i * k:(i + 1) * k]) for i in range(len(x))])
