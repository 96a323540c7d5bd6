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


AXIS_NAMES = ("ulnar/radial", "flexion/extension")


def moving_axes(ref: np.ndarray) -> list[int]:
    """The axes the reference moves, the main one first (both for a circle, one for a bend)."""
    ref = np.asarray(ref)
    a = _main_axis(ref)
    peak = np.max(np.abs(ref), axis=0)
    return [a] + [i for i in range(ref.shape[1]) if i != a and peak[i] >= 0.05 * peak[a] > 0]


def paper_figures(folder: Path, t, ref, theta, u, cfg: WristConfig, title: str = "") -> list[Path]:
    folder = Path(folder)
    ref, theta, u = np.asarray(ref), np.asarray(theta), np.asarray(u)
    axes = moving_axes(ref)
    both = len(axes) > 1

    def tag(label: str, a: int) -> str:  # (one axis: the paper's labels as they are)
        return f"{label}, {AXIS_NAMES[a]}" if both else label

    beam = Beam.from_config(cfg)
    out = []

    def save(fig, name):
        fig.tight_layout()
        path = folder / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        out.append(path)

    def legend(ax):  # (both axes: six entries, beside the data, not over it)
        if both:
            ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        else:
            ax.legend()

    # a reference wide and pale beneath its output: an output that follows it stays visible on it
    # (black for one axis, as the paper's; both: each in its output's colour)
    REF = {"alpha": 0.45, "linewidth": 2.5, "zorder": 2}

    def ref_colour(line):
        return line.get_color() if both else "k"

    size = (9, 4) if both else (6, 4)

    fig, ax = plt.subplots(figsize=size)
    for a in axes:
        line, = ax.plot(t, theta[:, a], label=tag("output (theta_o)", a), zorder=3)
        ax.plot(t, ref[:, a], "--", color=ref_colour(line), label=tag("desired (theta_b)", a), **REF)
    ylabel = "bending angle (rad)" if both else f"{AXIS_NAMES[axes[0]]} bending angle (rad)"
    ax.set(xlabel="time (s)", ylabel=ylabel, title=title or "desired vs output angle")
    ax.grid(True, alpha=0.3)
    legend(ax)
    save(fig, FIGURES[0])

    fig, ax = plt.subplots(figsize=size)
    for a in axes:
        ax.plot(t, theta[:, a] - ref[:, a], label=AXIS_NAMES[a] if both else None)
    ax.set(xlabel="time (s)", ylabel="error theta_o - theta_b (rad)", title="error vs time")
    ax.grid(True, alpha=0.3)
    if both:
        ax.legend()
    save(fig, FIGURES[1])

    fig, ax = plt.subplots(figsize=size)
    for a in axes:
        ax.plot(theta[:, a], theta[:, a] - ref[:, a], label=AXIS_NAMES[a] if both else None)
    ax.set(xlabel="output angle (rad)", ylabel="error (rad)", title="error vs angle")
    ax.grid(True, alpha=0.3)
    if both:
        ax.legend()
    save(fig, FIGURES[2])

    fig, ax = plt.subplots(figsize=size)
    for a in axes:
        line, = ax.plot(t, beam.tmb_force(theta[:, a]), label=tag("output force (TMB of theta_o)", a), zorder=3)
        ax.plot(t, beam.tmb_force(ref[:, a]), "--", color=ref_colour(line),
                label=tag("reference force (TMB of theta_b)", a), **REF)
        ax.plot(t, u[:, a], alpha=0.6, label=tag("control force U", a))
    ax.set(xlabel="time (s)", ylabel="tendon force (N)", title="reference vs output tendon force")
    ax.grid(True, alpha=0.3)
    legend(ax)
    save(fig, FIGURES[3])
    return out
