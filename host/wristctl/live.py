"""What `wristctl run` shows while it runs: a one-line progress display on stderr and, with
`--live`, a matplotlib window (when a display and an interactive backend are available).

Progress line fields: run time / duration (s), reference and angle (deg, main axis), error
(deg), faults latched (names), link quality (MCU frames lost, retransmits), camera frames
(sent / lost). On a terminal the line is rewritten in place about 10 times a second; when
stderr is not a terminal (a log, a pipe) one line is printed per second.
"""
from __future__ import annotations

import math
import os
import sys
import time


class Progress:
    def __init__(self, duration_s: float, stream=None, enabled: bool = True):
        self.stream = stream or sys.stderr
        self.duration_s = duration_s
        self.enabled = enabled
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False
        self.period = 0.1 if self.tty else 1.0
        self._last = 0.0
        self._width = 0
        self.lines = 0

    @staticmethod
    def format(t: float, duration: float, ref: float, angle: float, faults: list[str], lost: int, retx: int,
               cam: tuple[int, int] | None = None) -> str:
        err = angle - ref if math.isfinite(angle) else math.nan
        s = (f"t {t:5.2f}/{duration:.2f} s  ref {math.degrees(ref):+6.2f} deg  angle {math.degrees(angle):+6.2f} deg  "
             f"err {math.degrees(err):+5.2f} deg  faults {','.join(faults) if faults else 'none'}  "
             f"frames lost {lost} retx {retx}")  # (not "link lost": that is a run's status when the port is gone)
        if cam is not None:
            s += f"  camera {cam[0]} sent {cam[1]} lost"
        return s

    def update(self, line_args: tuple, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < self.period:
            return
        self._last = now
        line = self.format(*line_args)
        if self.tty:
            pad = max(0, self._width - len(line))
            self.stream.write("\r" + line + " " * pad)
            self._width = len(line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.lines += 1

    def close(self) -> None:
        if self.enabled and self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0


def live_view_unavailable() -> str | None:
    """Why a live plot window cannot open here, or None when it can."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set: a headless session or ssh without -X)"
    try:
        import matplotlib
    except ImportError:
        return "matplotlib is not installed"
    backend = matplotlib.get_backend().lower()
    if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or backend.startswith("module://matplotlib_inline"):
        # try the usual interactive ones
        for b in ("QtAgg", "TkAgg", "GTK4Agg", "GTK3Agg", "WXAgg"):
            try:
                import matplotlib.pyplot as plt

                plt.switch_backend(b)
                return None
            except Exception:
                continue
        return (f"matplotlib has only headless backends here (current: {matplotlib.get_backend()}; "
                "install a GUI toolkit, e.g. apt-get install python3-tk, or pip install PyQt6)")
    return None


class LiveView:
    """A small matplotlib window: reference and angle of the main axis, and the error, vs time."""

    def __init__(self, duration_s: float, axis: int = 0):
        import matplotlib.pyplot as plt

        self.plt = plt
        plt.ion()
        self.fig, (self.ax1, self.ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
        self.fig.canvas.manager.set_window_title("wristctl run (live)")
        (self.l_ref,) = self.ax1.plot([], [], "k--", label="reference")
        (self.l_ang,) = self.ax1.plot([], [], "C0", label="angle")
        (self.l_err,) = self.ax2.plot([], [], "C3")
        self.ax1.set_ylabel("deg")
        self.ax2.set_ylabel("error (deg)")
        self.ax2.set_xlabel("t (s)")
        self.ax1.legend(loc="lower right")
        self.ax1.set_xlim(0, duration_s)
        self.axis = axis
        self._last = 0.0
        self.t: list[float] = []
        self.r: list[float] = []
        self.a: list[float] = []
        plt.show(block=False)

    def add(self, t: float, ref: float, angle: float) -> None:
        self.t.append(t)
        self.r.append(math.degrees(ref))
        self.a.append(math.degrees(angle))

    def refresh(self) -> None:
        now = time.monotonic()
        if now - self._last < 0.2:
            return
        self._last = now
        self.l_ref.set_data(self.t, self.r)
        self.l_ang.set_data(self.t, self.a)
        self.l_err.set_data(self.t, [a - r for a, r in zip(self.a, self.r)])
        for ax in (self.ax1, self.ax2):
            ax.relim()
            ax.autoscale_view(scalex=False)
        self.fig.canvas.draw_idle()
        self.fig.canvas.flush_events()

    def close(self) -> None:
        try:
            self.refresh()
            self.plt.ioff()
        except Exception:
            pass
