"""Camera feedback in simulation: the plant's pose -> rendered image -> the real tracker.

This is the piece `wristctl run --camera sim` needs: call `measure(theta_u, theta_f, t)` with
the plant's (or the virtual device's side-channel) pose at capture time t and send the
resulting angle as FEEDBACK only when `ok`; a lost frame sends nothing.
"""
from __future__ import annotations

from ..sim.camera import CameraRenderer, Effects
from .tracker import Measurement, Tracker, TrackerSettings


class RenderedFeedback:
    def __init__(self, effects: Effects = Effects(), seed: int = 0, settings: TrackerSettings = TrackerSettings(),
                 renderer: CameraRenderer | None = None) -> None:
        self.renderer = renderer or CameraRenderer(seed=seed)
        self.effects = effects
        self.tracker = Tracker(self.renderer.calibration, self.renderer.layout, settings)

    def measure(self, theta_u: float, theta_f: float, capture_time: float) -> Measurement:
        """Angles (rad) as the camera pipeline reports them for the true bend (rad)."""
        return self.tracker.process(self.renderer.render(theta_u, theta_f, self.effects), capture_time)
