"""Frame sources: a video file written and read back, an image folder, sim, dispatch."""
import math

import cv2
import numpy as np
import pytest

from wristctl.vision.sources import (
    ImageFolderSource, SimSource, SourceError, VideoFileSource, open_source, write_video,
)
from wristctl.vision.tracker import Tracker


def ramp(t):
    return math.radians(30.0) * t, math.radians(-20.0) * t


@pytest.fixture(scope="module")
def sim_frames():
    return list(SimSource(pose=ramp, fps=25.0, n_frames=8))


def test_sim_source_timestamps_and_truth(sim_frames):
    assert [f.index for f in sim_frames] == list(range(8))
    assert [f.capture_time for f in sim_frames] == pytest.approx([i / 25.0 for i in range(8)])
    assert sim_frames[4].truth == pytest.approx(ramp(4 / 25.0))
    assert sim_frames[0].image.shape == (480, 640)


def test_video_file_written_and_read_back(sim_frames, tmp_path):
    path = tmp_path / "run.avi"
    assert write_video(path, (f.image for f in sim_frames), fps=25.0) == 8
    src = open_source(str(path))
    assert isinstance(src, VideoFileSource)
    with src:
        back = list(src)
    assert len(back) == 8
    assert [f.capture_time for f in back] == pytest.approx([i / 25.0 for i in range(8)], abs=1e-3)
    for a, b in zip(sim_frames, back):
        assert np.array_equal(a.image, b.image)  # FFV1 is lossless
    t = Tracker()
    for a, b in zip(sim_frames, back):
        m = t.process(b.image, b.capture_time)
        assert m.ok and m.capture_time == b.capture_time
        assert abs(m.theta_u - a.truth[0]) < math.radians(0.5) and abs(m.theta_f - a.truth[1]) < math.radians(0.5)


def test_lossy_video_still_tracks(sim_frames, tmp_path):
    path = tmp_path / "run_mjpg.avi"
    write_video(path, (f.image for f in sim_frames[:3]), fps=25.0, codec="MJPG")
    t = Tracker()
    with VideoFileSource(path) as src:
        ms = [t.process(f.image, f.capture_time) for f in src]
    assert len(ms) == 3 and all(m.ok for m in ms)


def test_image_folder(sim_frames, tmp_path):
    for f in sim_frames[:4]:
        cv2.imwrite(str(tmp_path / f"frame_{f.index:03d}.png"), f.image)
    (tmp_path / "notes.txt").write_text("not an image")
    src = open_source(str(tmp_path), fps=10.0)
    assert isinstance(src, ImageFolderSource)
    frames = list(src)
    assert len(frames) == 4 and [f.capture_time for f in frames] == pytest.approx([0, 0.1, 0.2, 0.3])
    assert np.array_equal(frames[2].image, sim_frames[2].image)


def test_open_source_errors(tmp_path):
    assert isinstance(open_source("sim", n_frames=1), SimSource)
    with pytest.raises(SourceError, match="nope.avi.: no such file or folder"):
        open_source(str(tmp_path / "nope.avi"))
    with pytest.raises(SourceError, match="no images"):
        ImageFolderSource(tmp_path)
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"garbage")
    with pytest.raises(SourceError):
        VideoFileSource(bad)


def test_rendered_feedback_for_closed_loop():
    from wristctl.vision.feedback import RenderedFeedback

    fb = RenderedFeedback()
    m = fb.measure(math.radians(30.0), 0.0, 2.5)
    assert m.ok and m.capture_time == 2.5
    assert abs(m.theta_u - math.radians(30.0)) < math.radians(0.2) and abs(m.theta_f) < math.radians(0.2)
