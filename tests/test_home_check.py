"""The home check before a run arms: the wrist at its rest pose and at rest. A wrist swinging through
straight (as after a fault's relax) passed a one-frame check and was armed moving."""
from __future__ import annotations

import collections
import math
import threading
import time

import pytest

from wristctl.device_run import REST_SPREAD_RAD, REST_WINDOW_S, home_check
from wristctl.device_camera import CameraSample
from wristctl.link.client import DeviceError


class FakeCamera:
    """Samples at 60 Hz of theta_u = pose(t) (flexion 0), appended as a Feed does."""

    def __init__(self, pose):
        self.last = self.last_ok = None
        self.history = collections.deque(maxlen=256)
        self.error = None
        self._stop = threading.Event()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, args=(pose,), daemon=True)
        self._thread.start()

    def _run(self, pose):
        while not self._stop.is_set():
            t = time.monotonic() - self._t0
            s = CameraSample(capture_us=int(t * 1e6) & 0xFFFFFFFF, ok=True, theta_u=pose(t), theta_f=0.0)
            self.history.append(s)
            self.last = self.last_ok = s
            time.sleep(1 / 60)

    def close(self):
        self._stop.set()
        self._thread.join(1.0)


@pytest.fixture
def camera():
    made = []

    def make(pose):
        made.append(FakeCamera(pose))
        return made[-1]

    yield make
    for c in made:
        c.close()


TOL = math.radians(5.0)


def test_a_still_wrist_near_straight_passes_with_every_frame_of_the_window(camera):
    home = home_check(camera(lambda t: math.radians(0.5) + math.radians(0.05) * math.sin(40 * t)), "home", TOL)
    assert home["samples"] >= 0.5 * REST_WINDOW_S * 60 and home["spread_rad"] < REST_SPREAD_RAD
    assert home["theta_u_rad"] == pytest.approx(math.radians(0.5), abs=math.radians(0.1))


def test_a_wrist_swinging_through_straight_is_refused_as_moving(camera):
    # 3 deg at 1.5 Hz: every frame within the 5 deg tolerance, 2.8+ deg of motion in the window
    with pytest.raises(DeviceError, match=r"home: the wrist is moving: the camera saw it move \d+\.\d deg in 0.2 s"):
        home_check(camera(lambda t: math.radians(3.0) * math.sin(2 * math.pi * 1.5 * t)), "home", TOL)


def test_a_wrist_away_from_straight_is_refused_with_its_angle(camera):
    with pytest.raises(DeviceError, match=r"not at its rest pose: the camera reads \+8\.0 deg ulnar"):
        home_check(camera(lambda t: math.radians(8.0)), "home", TOL)


def test_no_camera_no_check():
    assert home_check(None, "home", TOL) is None
