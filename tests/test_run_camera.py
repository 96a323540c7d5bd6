"""The real-camera feed of `wristctl run` (frames -> Tracker -> FEEDBACK in MCU time) with a
rendered frame source in place of the camera, and the progress line."""
from __future__ import annotations

import math
import time

import pytest
from click.testing import CliRunner

from wristctl.device_camera import LiveCamera
from wristctl.live import Progress, live_view_unavailable
from wristctl.vision.layout import default_layout
from wristctl.vision.sources import Frame, FrameSource

# Real time against a twin paced by the wall clock: a stall of this 2-core machine can trip the
# device's own watchdogs (the firmware doing its job); such a test gets one more try, never more.
pytestmark = pytest.mark.flaky(reruns=1, reruns_delay=1)


class FakeClient:
    def __init__(self, link_down=False):
        self.sent = []
        self.link_down = link_down

    def stream(self, name, **fields):
        if self.link_down:
            from wristctl.link.transport import LinkError

            raise LinkError("gone")
        self.sent.append((name, fields))


class Poses(FrameSource):
    """Rendered frames of given poses (None: a frame with the disc-5 marker covered), host clock times."""

    def __init__(self, poses):
        from wristctl.sim.camera import CameraRenderer

        self.r = CameraRenderer()
        self.poses = list(poses)
        self.i = 0

    def read(self):
        if self.i >= len(self.poses):
            time.sleep(0.01)
            return None
        p = self.poses[self.i]
        img = self.r.render(*(p or (0.0, 0.0)))
        if p is None:
            img[:, :] = 255  # nothing to see
        self.i += 1
        return Frame(img, 100.0 + 0.02 * self.i, self.i - 1)


def test_live_camera_sends_tracked_angles_in_mcu_time_and_nothing_when_lost():
    from wristctl.vision.calibration import default_calibration

    poses = [(math.radians(30), 0.0), None, (0.0, math.radians(-20))]
    cl = FakeClient()
    cam = LiveCamera(cl, 0, default_calibration(), default_layout(), "cal.json", source=Poses(poses))
    assert cam.check_frame_size() == (640, 480)
    cam.source.i = 0
    cam.set_clock_offset(5_000_000.0)  # MCU = host + 5 s
    cam.enabled.set()
    cam.start()
    cam.join(5.0)
    assert cam.error and "stopped delivering frames" in cam.error  # the end of the source is reported
    assert cam.frames == 3 and cam.lost == 1 and cam.sent == 2 == len(cl.sent)
    (n1, f1), (n2, f2) = cl.sent
    assert n1 == n2 == "feedback"
    assert f1["ulnar_radial"] == pytest.approx(math.radians(30), abs=math.radians(0.3))
    assert f2["flexion_extension"] == pytest.approx(math.radians(-20), abs=math.radians(0.3))
    assert f1["capture_us"] == round((100.0 + 0.02) * 1e6 + 5_000_000)  # host capture time -> MCU time
    assert cam.describe()["calibration_file"] == "cal.json"
    assert cam.describe()["lost_reasons"] == {"no marker detected (base id 0, disc-5 id 1)": 1}  # (the frame lost: why)
    from wristctl.cmd_device import _most_lost

    assert _most_lost(cam) == " (most often: no marker detected (base id 0, disc-5 id 1))"  # (the run's link line)


def test_unopenable_camera_is_a_clear_error(tmp_path):
    from wristctl.cmd_device import run
    from wristctl.vision.calibration import default_calibration

    cal = tmp_path / "cal.json"
    c = default_calibration()
    type(c)(c.camera_matrix, c.dist_coeffs, c.image_size, 0.3, 12, "test").save(cal)
    r = CliRunner().invoke(run, ["--port", "sim", "--camera", "/dev/video-none", "--calibration", str(cal), "--yes"])
    assert r.exit_code == 1 and "cannot open camera '/dev/video-none'" in r.output


def test_progress_line_and_live_view_reason(monkeypatch):
    s = Progress.format(1.5, 6.0, math.radians(20), math.radians(19.5), [], 2, 1, (90, 3))
    assert s == ("t  1.50/6.00 s  ref +20.00 deg  angle +19.50 deg  err -0.50 deg  faults none  "
                 "frames lost 2 retx 1  camera 90 sent 3 lost")
    assert "faults feedback_watchdog" in Progress.format(1, 6, 0, 0, ["feedback_watchdog"], 0, 0)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert live_view_unavailable().startswith("no display")
    monkeypatch.setenv("DISPLAY", ":99")
    why = live_view_unavailable()  # here: matplotlib has no GUI toolkit (or it has one: None)
    assert why is None or "headless" in why


def test_a_missing_camera_index_is_one_line_without_opencvs_own_warnings():
    import subprocess
    import sys

    # (OpenCV's warnings go to the process's stderr from C++: only a child process shows them)
    r = subprocess.run([sys.executable, "-c", "from wristctl.cli import main; main()", "track", "--source", "7"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "cannot open camera 7" in r.stderr, r.stderr
    assert "[ WARN" not in r.stderr and "VIDEOIO" not in r.stderr, r.stderr


class StopsAfter(FrameSource):
    """A camera at 60 Hz that shows the wrist at rest, then is unplugged: its grab fails."""

    def __init__(self, device, width=640, height=480, frames=90):
        from wristctl.sim.camera import CameraRenderer

        self.image = CameraRenderer().render(0.0, 0.0)
        self.left = frames

    def read(self):
        time.sleep(1 / 60)
        if self.left <= 0:
            return None
        self.left -= 1
        return Frame(self.image, time.monotonic(), 0)


def test_a_camera_unplugged_mid_run_is_named_beside_the_fault_it_causes(tmp_path, monkeypatch):
    import json

    from wristctl.cli import main
    from wristctl.vision import sources
    from wristctl.vision.calibration import default_calibration

    cal = tmp_path / "cal.json"
    c = default_calibration()
    type(c)(c.camera_matrix, c.dist_coeffs, c.image_size, 0.3, 12, "test").save(cal)
    monkeypatch.setattr(sources, "CameraSource", StopsAfter)  # (1.5 s: the home checks, then part of the run)
    r = CliRunner().invoke(main, ["run", "--port", "sim", "--camera", "0", "--calibration", str(cal), "--yes", "--out",
                                  str(tmp_path), "--name", "r", "-t", "ulnar-30:amp_deg=1", "--duration", "3"])
    assert r.exit_code == 1, r.output
    assert "feedback_watchdog (camera 0 stopped delivering frames after" in r.output, r.output
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"].startswith("fault: ") and "camera 0 stopped delivering frames" in meta["status"]
    assert "unplugged" in meta["camera_feed"]["error"]


def test_feedback_the_link_could_not_take_is_counted():
    from wristctl.vision.calibration import default_calibration

    cl = FakeClient(link_down=True)
    cam = LiveCamera(cl, 0, default_calibration(), default_layout(), "cal.json", source=Poses([(0.0, 0.0)] * 3))
    cam.set_clock_offset(0.0)
    cam.enabled.set()
    cam.start()
    cam.join(5.0)
    assert cam.frames == 3 and cam.sent == 0 and cam.send_errors == 3
