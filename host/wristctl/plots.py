"""The paper's figures for one run: desired vs output angle, error vs time, error vs angle,
reference vs output tendon force. Angles are plotted in radians, as in the paper."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; the live view picks its own backend
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .config import WristConfig  # noqa: E402
from .model import Beam  # noqa: E402

FIGURES = ("angle.png", "error_time.png", "error_angle.png", "force.png")


def _main_axis(ref: np.ndarray) -> int:
    return int(np.argmax(np.max(np.abs(ref), axis=0)))


def paper_figures(folder: Path, t, ref, theta, u, cfg: WristConfig, title: str = "") -> list[Path]:
    folder = Path(folder)
    ref, theta, u = np.asarray(ref), np.asarray(theta), np.asarray(u)
    a = _main_axis(ref)
    axis_name = ("ulnar/radial", "flexion/extension")[a]
    err = theta[:, a] - ref[:, a]
    beam = Beam.from_config(cfg)
    out = []

    def save(fig, name):
        fig.tight_layout()
        path = folder / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append(path)

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t, ref[:, a], "--", label="desired (theta_b)")
    ax.plot(t, theta[:, a], label="output (theta_o)")
    ax.set(xlabel="time (s)", ylabel=f"{axis_name} bending angle (rad)", title=title or "desired vs output angle")
    ax.grid(True, alpha=0.3)
    ax.legend()
    save(fig, FIGURES[0])

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t, err)
    ax.set(xlabel="time (s)", ylabel="error theta_o - theta_b (rad)", title="error vs time")
    ax.grid(True, alpha=0.3)
    save(fig, FIGURES[1])

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(theta[:, a], err)
    ax.set(xlabel="output angle (rad)", ylabel="error (rad)", title="error vs angle")
    ax.grid(True, alpha=0.3)
    save(fig, FIGURES[2])

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t, beam.tmb_force(ref[:, a]), "--", label="reference force (TMB of theta_b)")
    ax.plot(t, beam.tmb_force(theta[:, a]), label="output force (TMB of theta_o)")
    ax.plot(t, u[:, a], alpha=0.6, label="control force U")
    ax.set(xlabel="time (s)", ylabel="tendon force (N)", title="reference vs output tendon force")
    ax.grid(True, alpha=0.3)
    ax.legend()
    save(fig, FIGURES[3])
    return out
