"""The vision commands through click's runner (not yet registered on the main CLI)."""
import csv
import json
import math

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from wristctl.vision.commands import bench_vision_cmd, camera, markers, track
from wristctl.vision.layout import default_layout


def test_track_sim_records_csv(tmp_path):
    out = tmp_path / "angles.csv"
    r = CliRunner().invoke(track, ["-n", "6", "--every", "3", "--record", str(out)])
    assert r.exit_code == 0, r.output
    assert "ulnar/radial" in r.output and "deg" in r.output and "fps" in r.output
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 6
    for row in rows:
        assert row["ok"] == "1"
        assert abs(float(row["theta_ulnar_rad"]) - float(row["true_theta_ulnar_rad"])) < math.radians(0.5)
        assert abs(float(row["theta_flexion_rad"]) - float(row["true_theta_flexion_rad"])) < math.radians(0.5)


def test_track_json_summary():
    r = CliRunner().invoke(track, ["-n", "3", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output.strip().splitlines()[-1])
    assert s["frames"] == 3 and s["lost"] == 0


def test_track_reports_lost_frames(tmp_path):
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((480, 640), 128, np.uint8))
    r = CliRunner().invoke(track, ["-s", str(tmp_path), "--every", "1"])
    assert r.exit_code == 0, r.output
    assert "LOST: no marker detected (base id 0, disc-5 id 1)" in r.output


def test_markers_sheet_at_physical_size(tmp_path):
    r = CliRunner().invoke(markers, ["-o", str(tmp_path / "sheet")])
    assert r.exit_code == 0, r.output
    pdf = (tmp_path / "sheet.pdf").read_bytes()
    assert pdf[:4] == b"%PDF" and b"/Subtype /Image" not in pdf  # vector: sharp at any printer resolution
    img = cv2.imread(str(tmp_path / "sheet.png"), cv2.IMREAD_GRAYSCALE)
    assert abs(img.shape[0] - 3508) <= 1 and abs(img.shape[1] - 2480) <= 1  # A4 at 300 dpi
    lay = default_layout()
    det = cv2.aruco.ArucoDetector(lay.aruco_dictionary, cv2.aruco.DetectorParameters())
    corners, ids, _ = det.detectMarkers(img)
    found = {int(i): c.reshape(4, 2) for i, c in zip(ids.ravel(), corners)}
    for mid in (lay.base_id, lay.tip_id):
        side_px = np.linalg.norm(np.roll(found[mid], -1, axis=0) - found[mid], axis=1).mean()
        assert side_px == pytest.approx(lay.size_of(mid) * 1000 / 25.4 * 300, rel=0.01)
    # and the ChArUco board is on it
    from wristctl.vision.calibration import detect_board

    assert detect_board(cv2.resize(img, None, fx=0.3, fy=0.3, interpolation=cv2.INTER_AREA)) is not None


def test_camera_calibrate_refuses_and_writes_nothing(tmp_path):
    shots = tmp_path / "shots"
    shots.mkdir()
    cv2.imwrite(str(shots / "a.png"), np.full((480, 640), 128, np.uint8))
    out = tmp_path / "camera.json"
    r = CliRunner().invoke(camera, ["calibrate", "-s", str(shots), "-o", str(out)])
    assert r.exit_code != 0
    assert "calibration refused" in r.output and "need at least 8 views" in r.output
    assert not out.exists()


def test_camera_calibrate_names_the_photos_without_the_board(tmp_path):
    from wristctl.sim.camera import charuco_views
    from wristctl.vision.calibration import default_calibration

    shots = tmp_path / "shots"
    shots.mkdir()
    for i, img in enumerate(charuco_views(default_calibration(), 8, seed=3)):
        # (two retakes to ask for: one out of focus, one of the wall)
        img = cv2.GaussianBlur(img, (0, 0), 8) if i == 2 else np.full_like(img, 128) if i == 5 else img
        cv2.imwrite(str(shots / f"view_{i:02d}.png"), img)
    r = CliRunner().invoke(camera, ["calibrate", "-s", str(shots), "-o", str(tmp_path / "c.json")])
    assert r.exit_code == 1 and "only 6 of 8 images show the ChArUco board" in r.output, r.output
    assert "; no board found in view_02.png, view_05.png" in r.output and not (tmp_path / "c.json").exists()
    assert "(the board still, in focus and lit, tilted" in r.output  # (a blurred photo finds no board)


def test_bench_vision_json():
    from wristctl.cli import main

    # (through `wristctl bench`, whose vision command takes the pipeline's own options)
    r = CliRunner().invoke(main, ["bench", "vision", "--frames", "12", "--sweep-step", "0", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    for k in ("fps", "latency_ms", "median_abs_error_deg", "p99_abs_error_deg"):
        assert math.isfinite(d[k])
    assert d["bench"] == "vision" and d["frames"] == 12 and d["lost"] == 0 and d["sweep_frames"] == 0


def test_bench_vision_includes_the_axis_sweep():
    r = CliRunner().invoke(bench_vision_cmd, ["--frames", "4", "--sweep-step", "10", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["sweep_frames"] == 2 * 11 + 2 * 101 and d["frames"] == 4 + d["sweep_frames"]
    assert d["lost"] == 0 and d["sweep_max_abs_error_deg"] <= 0.5


def test_help_texts_have_examples():
    for cmd in (track, markers, bench_vision_cmd):
        assert "Example" in CliRunner().invoke(cmd, ["--help"]).output
    assert "Example" in CliRunner().invoke(camera, ["calibrate", "--help"]).output


def test_camera_calibrate_from_a_folder(tmp_path):
    from wristctl.sim.camera import charuco_views
    from wristctl.vision.calibration import Calibration, default_calibration

    shots = tmp_path / "shots"
    shots.mkdir()
    for i, img in enumerate(charuco_views(default_calibration(), 9, seed=3)):
        cv2.imwrite(str(shots / f"view_{i:02d}.png"), img)
    out = tmp_path / "camera.json"
    r = CliRunner().invoke(camera, ["calibrate", "-s", str(shots), "-o", str(out)])
    assert r.exit_code == 0, r.output
    cal = Calibration.load(out)
    assert cal.n_views == 9 and cal.rms_px < 0.5
    assert cal.fx == pytest.approx(700.0, rel=0.01)


def test_camera_calibrate_json_is_one_object_on_stdout(tmp_path):
    from wristctl.sim.camera import charuco_views
    from wristctl.vision.calibration import default_calibration

    shots = tmp_path / "shots"
    shots.mkdir()
    for i, img in enumerate(charuco_views(default_calibration(), 9, seed=3)):
        cv2.imwrite(str(shots / f"view_{i:02d}.png"), img)
    (shots / "broken.png").write_bytes(b"not a png")
    out = tmp_path / "camera.json"
    r = CliRunner().invoke(camera, ["calibrate", "-s", str(shots), "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["out"] == str(out) and d["saved"] and d["n_views"] == 9 and d["images"] == 9
    assert d["unreadable"] == [str(shots / "broken.png")] and "broken.png could not be read" in r.stderr
    assert d["fx_px"] == pytest.approx(700.0, rel=0.01) and d["image_size_px"] == [640, 480]
    assert d["rms_reprojection_error_px"] < 0.5 and len(d["dist_coeffs"]) == 5
    # a video: each view found is progress, on stderr
    from wristctl.vision.sources import write_video

    video = tmp_path / "board.avi"
    write_video(video, charuco_views(default_calibration(), 9, seed=3), fps=2.0)
    r = CliRunner().invoke(camera, ["calibrate", "-s", str(video), "--views", "9", "--interval", "0", "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["n_views"] == 9 and "view 9/9: board found" in r.stderr
    r = CliRunner().invoke(camera, ["calibrate", "-s", str(shots / "none"), "-o", str(tmp_path / "x.json"), "--json"])
    assert r.exit_code == 1 and r.stdout == "" and "none': no such file or folder" in r.stderr, r.output


def test_outputs_go_into_new_folders_or_fail_in_one_line(tmp_path):
    r = CliRunner().invoke(markers, ["-o", str(tmp_path / "new" / "sheet")])
    assert r.exit_code == 0 and (tmp_path / "new" / "sheet.png").is_file(), r.output
    r = CliRunner().invoke(track, ["-s", "sim", "-n", "2", "--record", str(tmp_path / "new2" / "a.csv")])
    assert r.exit_code == 0 and (tmp_path / "new2" / "a.csv").is_file(), r.output
    (tmp_path / "file").write_text("")
    r = CliRunner().invoke(markers, ["-o", str(tmp_path / "file" / "sheet")])
    assert r.exit_code == 1 and r.output.startswith("Error: --out") and "Traceback" not in r.output, r.output


def test_calibrate_on_the_sim_camera_recovers_its_intrinsics(tmp_path):
    # (-s sim: the simulated camera shown the board; OpenCV's calibration of its views must give back
    # the intrinsics it was rendered with, the track's default sim calibration)
    from wristctl.vision.calibration import Calibration, default_calibration

    r = CliRunner().invoke(camera, ["calibrate", "-s", "sim", "--views", "12", "-o", str(tmp_path / "c.json"), "--json"])
    assert r.exit_code == 0, r.output
    got, truth = Calibration.load(str(tmp_path / "c.json")), default_calibration()
    assert tuple(got.image_size) == tuple(truth.image_size) and got.n_views == 12 and got.rms_px < 0.3
    for a in ("fx", "fy", "cx", "cy"):
        assert getattr(got, a) == pytest.approx(getattr(truth, a), abs=2.0), a


def test_the_sheets_rectangles_are_exactly_the_black_pixels():
    from wristctl.vision.layout import CharucoSpec
    from wristctl.vision.sheet import _black_rectangles

    lay = default_layout()
    for img in (lay.marker_image(lay.base_id, cell_px=1), CharucoSpec().image(px_per_square=350)):
        back = np.zeros(img.shape, bool)
        for c, r, w, h in _black_rectangles(img):
            assert not back[r:r + h, c:c + w].any()  # no overlaps
            back[r:r + h, c:c + w] = True
        assert np.array_equal(back, img < 128)


def test_track_says_a_live_camera_that_stops_and_keeps_what_it_recorded(tmp_path, monkeypatch):
    from wristctl.sim.camera import CameraRenderer
    from wristctl.vision import sources

    class Unplugged(sources.CameraSource):  # (5 frames, then its grab fails)
        def __init__(self, device, width=640, height=480):
            self.name, self.image, self.left = f"camera {device}", CameraRenderer().render(0.0, 0.0), 5

        def read(self):
            self.left -= 1
            return sources.Frame(self.image, 0.1 * (5 - self.left), 5 - self.left) if self.left >= 0 else None

        def close(self):
            pass

    monkeypatch.setattr(sources, "CameraSource", Unplugged)
    out = tmp_path / "a.csv"
    r = CliRunner().invoke(track, ["-s", "0", "--record", str(out)])
    assert r.exit_code == 1, r.output
    assert f"camera 0 stopped delivering frames after 5: unplugged, or taken by another program? (the 5 frames are in {out})" \
        in r.output
    assert len(list(csv.DictReader(out.open()))) == 5
    r = CliRunner().invoke(track, ["-s", "0", "-n", "5", "--json"])  # (as many as asked for: done)
    assert r.exit_code == 0 and json.loads(r.stdout)["camera_stopped"] is False, r.output
