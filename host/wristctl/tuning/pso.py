"""Particle swarm optimisation in numpy, with bounds, a seed and resumable state.

Global-best PSO with constriction-style constants (w = 0.7298, c1 = c2 = 1.49618, Clerc and
Kennedy 2002); positions are clipped to the bounds and the velocity component that pushed a
particle out is zeroed. The swarm is evaluated one generation at a time through `evaluate`,
which takes an (n, d) array and returns n costs, so the caller decides how to parallelise.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

W, C1, C2 = 0.7298, 1.49618, 1.49618


@dataclass
class SwarmState:
    x: np.ndarray
    v: np.ndarray
    pbest_x: np.ndarray
    pbest_f: np.ndarray
    gbest_x: np.ndarray
    gbest_f: float
    iteration: int
    rng_state: dict
    history: list[float] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "x": self.x.tolist(), "v": self.v.tolist(), "pbest_x": self.pbest_x.tolist(),
            "pbest_f": [None if not np.isfinite(f) else float(f) for f in self.pbest_f],
            "gbest_x": self.gbest_x.tolist(), "gbest_f": float(self.gbest_f),
            "iteration": self.iteration, "rng_state": self.rng_state, "history": self.history,
        }

    @classmethod
    def from_json(cls, d: dict) -> "SwarmState":
        return cls(
            x=np.array(d["x"]), v=np.array(d["v"]), pbest_x=np.array(d["pbest_x"]),
            pbest_f=np.array([np.inf if f is None else f for f in d["pbest_f"]]),
            gbest_x=np.array(d["gbest_x"]), gbest_f=_cost(d["gbest_f"]), iteration=int(d["iteration"]),
            rng_state=d["rng_state"], history=[_cost(f) for f in d.get("history", [])],
        )


def _cost(f) -> float:
    return np.inf if f is None else float(f)  # JSON files hold null for an infinite (failed) cost


def _finite(f: np.ndarray) -> np.ndarray:
    f = np.asarray(f, dtype=float)
    return np.where(np.isfinite(f), f, np.inf)


def init_swarm(evaluate, lo, hi, n_particles: int, seed: int, start: np.ndarray | None = None) -> SwarmState:
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    x = lo + rng.random((n_particles, len(lo))) * (hi - lo)
    if start is not None:
        x[0] = np.clip(start, lo, hi)  # the user's start point is one of the particles
    v = (rng.random(x.shape) - 0.5) * (hi - lo) * 0.2
    f = _finite(evaluate(x))
    best = int(np.argmin(f))
    return SwarmState(x, v, x.copy(), f.copy(), x[best].copy(), float(f[best]), 0,
                      rng.bit_generator.state, [float(f[best])])


def step(state: SwarmState, evaluate, lo, hi) -> SwarmState:
    rng = np.random.default_rng()
    rng.bit_generator.state = state.rng_state
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    r1, r2 = rng.random(state.x.shape), rng.random(state.x.shape)
    v = W * state.v + C1 * r1 * (state.pbest_x - state.x) + C2 * r2 * (state.gbest_x - state.x)
    x = state.x + v
    out = (x < lo) | (x > hi)
    x = np.clip(x, lo, hi)
    v[out] = 0.0
    f = _finite(evaluate(x))
    better = f < state.pbest_f
    pbest_x = np.where(better[:, None], x, state.pbest_x)
    pbest_f = np.where(better, f, state.pbest_f)
    best = int(np.argmin(pbest_f))
    gbest_x, gbest_f = (pbest_x[best].copy(), float(pbest_f[best])) if pbest_f[best] < state.gbest_f else (state.gbest_x, state.gbest_f)
    return SwarmState(x, v, pbest_x, pbest_f, gbest_x, gbest_f, state.iteration + 1,
                      rng.bit_generator.state, state.history + [gbest_f])


def minimize(evaluate: Callable[[np.ndarray], np.ndarray], lo, hi, n_particles=30, iterations=50, seed=0,
             start=None, state: SwarmState | None = None, callback=None) -> SwarmState:
    """Run (or resume) the swarm until `iterations` generations are done.

    callback(state) is called after every generation (progress, checkpoints); it may return
    True to stop early.
    """
    if state is None:
        state = init_swarm(evaluate, lo, hi, n_particles, seed, start)
        if callback and callback(state):
            return state
    while state.iteration < iterations:
        state = step(state, evaluate, lo, hi)
        if callback and callback(state):
            break
    return state
