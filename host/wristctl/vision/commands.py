"""The vision CLI edge: `track`, `camera calibrate`, `markers`, and `bench vision`.

Angles are radians inside; here they are printed in degrees, labelled. cli.py registers the
commands; bench_vision_cmd is `bench vision` (cmd_bench.py).
"""
from __future__ import annotations

import csv
import json
import math
import os
import sys
import time

import click

from ..cli_types import FiniteRange

CSV_COLUMNS = [
    "capture_time_s", "ok", "theta_ulnar_rad", "theta_flexion_rad", "reason",
    "base_reprojection_px", "tip_reprojection_px", "fit_rms_px", "base_size_px", "tip_size_px",
    "true_theta_ulnar_rad", "true_theta_flexion_rad",
]


def _load_calibration(path: str | None, source: str):
    from .calibration import Calibration, CalibrationError, default_calibration

    if path is None:
        if source != "sim":
            click.echo("warning: no --calibration given; using the default sim intrinsics (700 px focal length, "
                       "no distortion). Angles from a real camera will be biased: run 'wristctl camera calibrate'.", err=True)
        return default_calibration()
    try:
        cal = Calibration.load(path)
    except CalibrationError as exc:
        raise click.ClickException(str(exc)) from None
    if cal.rms_px > 1.0:  # (what `wristctl run` refuses; here a warning: track is the tool to look with)
        click.echo(f"warning: {path} has an RMS reprojection error of {cal.rms_px:.2f} px (above 1 px): angles from it "
                   "are unreliable, and `wristctl run` refuses it", err=True)
    return cal


def _check_frame_size(image, cal, path: str | None) -> None:
    h, w = image.shape[:2]
    if (w, h) != tuple(cal.image_size):
        where = path or "the default sim calibration"
        raise click.ClickException(f"the frames are {w}x{h} px but {where} was made at {cal.image_size[0]}x"
                                   f"{cal.image_size[1]} px: use the same camera mode, or calibrate this one")


def _fmt(v: float, spec: str = "+7.2f") -> str:
    return format(v, spec) if math.isfinite(v) else "   -   "


@click.command("track", epilog="""\b
Examples:
  wristctl track                                 rendered camera, slow sweep, 300 frames
  wristctl track --source 0 -c camera.json       first camera, live, until Ctrl-C
  wristctl track -s run.avi -c camera.json --record angles.csv
  wristctl track -s shots/ --every 1             a folder of images, in name order
""")
@click.option("--source", "-s", default="sim", show_default=True,
              help="'sim', a camera index (0), a device path (/dev/video0), a video file or an image folder.")
@click.option("--calibration", "-c", "calibration_path", type=click.Path(exists=True, dir_okay=False),
              help="Camera calibration JSON from 'wristctl camera calibrate' (default: the sim camera's).")
@click.option("--record", type=click.Path(dir_okay=False), help="Save every frame's result as CSV (angles in rad).")
@click.option("--frames", "-n", type=click.IntRange(min=1), default=None, help="Stop after N frames (default: 300 for sim, else until the source ends or Ctrl-C).")
@click.option("--fps", type=FiniteRange(min=0.1, max=1000.0), default=30.0, show_default=True, help="Frame rate that timestamps sim and image-folder frames.")
@click.option("--every", type=click.IntRange(min=1), default=10, show_default=True, help="Print one line every N frames.")
@click.option("--model-fit/--no-model-fit", default=False, show_default=True,
              help="Refine the angles jointly over both markers through the constant-curvature kinematics.")
@click.option("--json", "as_json", is_flag=True, help="Print only a JSON summary at the end.")
def track(source, calibration_path, record, frames, fps, every, model_fit, as_json):
    """Live readout of the wrist's bending angles from the two ArUco markers.

    Shows ulnar(+)/radial(-) and flexion(+)/extension(-) in degrees, the frame rate, and
    the quality: each marker's reprojection error and size in pixels, or LOST with the
    reason (a missing or cut-off marker never gives an angle).
    """
    from .sources import CameraSource, SourceError, open_source
    from .tracker import Tracker, TrackerSettings

    cal = _load_calibration(calibration_path, source)
    if frames is None and source == "sim":
        frames = 300
    try:
        src = open_source(source, fps=fps, n_frames=frames if source == "sim" else None)
    except SourceError as exc:
        raise click.ClickException(str(exc)) from None
    tracker = Tracker(cal, settings=TrackerSettings(kinematic_refinement=model_fit))
    out = None
    writer = None
    if record:
        out = _open_output(record, "--record")
        writer = csv.writer(out)
        writer.writerow(CSV_COLUMNS)
    n = lost = 0
    interrupted = False
    t_start = time.perf_counter()
    t_win, n_win, rate = t_start, 0, math.nan
    busy = 0.0
    try:
        with src:
            for frame in src:
                if n == 0:
                    _check_frame_size(frame.image, cal, calibration_path)
                t0 = time.perf_counter()
                m = tracker.process(frame.image, frame.capture_time)
                busy += time.perf_counter() - t0
                n += 1
                n_win += 1
                lost += not m.ok
                now = time.perf_counter()
                if now - t_win >= 0.5:
                    rate, t_win, n_win = n_win / (now - t_win), now, 0
                if writer:
                    tu, tf = frame.truth if frame.truth else (math.nan, math.nan)
                    writer.writerow([f"{m.capture_time:.6f}", int(m.ok), m.theta_u, m.theta_f, m.reason,
                                     m.base_reprojection_px, m.tip_reprojection_px, m.fit_rms_px,
                                     m.base_size_px, m.tip_size_px, tu, tf])
                if not as_json and every > 0 and (n - 1) % every == 0:
                    r = rate if math.isfinite(rate) else n / max(now - t_start, 1e-9)
                    head = f"t {m.capture_time:8.3f} s | {r:6.1f} fps | "
                    if m.ok:
                        line = (f"ulnar/radial {_fmt(math.degrees(m.theta_u))} deg | flexion/extension "
                                f"{_fmt(math.degrees(m.theta_f))} deg | reproj base/tip {m.base_reprojection_px:.3f}/"
                                f"{m.tip_reprojection_px:.3f} px | size base/tip {m.base_size_px:.0f}/{m.tip_size_px:.0f} px")
                        if frame.truth:
                            line += f" | true {math.degrees(frame.truth[0]):+.2f}/{math.degrees(frame.truth[1]):+.2f} deg"
                    else:
                        line = f"LOST: {m.reason}"
                    click.echo(head + line)
                if frames is not None and n >= frames:
                    break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if out:
            out.close()
    for name in getattr(src, "unreadable", []):
        click.echo(f"warning: {name} could not be read as an image: skipped", err=True)
    if n == 0:
        raise click.ClickException(f"no frame could be read from {source}")
    elapsed = time.perf_counter() - t_start
    # (a live camera runs until Ctrl-C or --frames: its end is a failure, an unplugged camera)
    camera_stopped = isinstance(src, CameraSource) and not interrupted and (frames is None or n < frames)
    summary = {"source": source, "frames": n, "lost": lost, "fps": n / elapsed if elapsed > 0 else math.nan,
               "pipeline_fps": n / busy if busy > 0 else math.nan, "record": record, "camera_stopped": camera_stopped}
    if as_json:
        from ..runs import jsonable

        click.echo(json.dumps(jsonable(summary), allow_nan=False))
    else:
        click.echo(f"{n} frames, {lost} lost, {summary['fps']:.1f} fps overall, tracker alone "
                   f"{summary['pipeline_fps']:.1f} fps" + (f"; recorded to {record}" if record else ""))
    if camera_stopped:
        raise click.ClickException(f"{src.name} stopped delivering frames after {n}: unplugged, or taken by another "
                                   "program?" + (f" (the {n} frames are in {record})" if record else ""))


@click.group("camera", epilog="""\b
Examples:
  wristctl camera calibrate -s shots/ -o camera.json      # from a folder of board photos
  wristctl track -s 0 -c camera.json                      # then track with it
""")
def camera():
    """Camera setup: intrinsic calibration from a ChArUco board."""


@camera.command("calibrate", epilog="""\b
Examples:
  wristctl camera calibrate -s shots/ -o camera.json      from a folder of board photos
  wristctl camera calibrate -s 0 --views 20 -o camera.json   live: a view every second
  wristctl camera calibrate -s shots/ --json              one JSON object on stdout (progress on stderr)
  wristctl camera calibrate -s sim -o sim-camera.json     no camera: the simulated one shown the board
The board is on the sheet from 'wristctl markers'.
""")
@click.option("--source", "-s", required=True,
              help="An image folder, a video file, a camera index / device path (live), or sim (the simulated camera "
                   "shown the board: its own calibration, to try the command without a camera).")
@click.option("--out", "-o", default="camera.json", show_default=True, type=click.Path(dir_okay=False), help="Calibration file to write.")
@click.option("--views", type=click.IntRange(min=3), default=20, show_default=True, help="Live/video: board views to collect.")
@click.option("--interval", type=FiniteRange(min=0.0), default=1.0, show_default=True,
              help="Live/video: seconds between collected views.")
@click.option("--min-views", type=click.IntRange(min=3), default=8, show_default=True, help="Refuse with fewer usable views.")
@click.option("--max-rms", type=FiniteRange(min=0.01, max=10.0), default=1.0, show_default=True,
              help="Refuse above this RMS reprojection error (px).")
@click.option("--timeout", "timeout_s", type=FiniteRange(min=1.0), default=300.0, show_default=True,
              help="Live/video: give up after this many seconds without enough board views.")
@click.option("--json", "as_json", is_flag=True,
              help="one JSON object on stdout (the file written and its intrinsics); progress goes to stderr")
def calibrate_cmd(source, out, views, interval, min_views, max_rms, timeout_s, as_json):
    """Compute intrinsics and distortion from ChArUco board views and save them with their
    RMS reprojection error; a bad calibration is refused and nothing is written."""
    from .calibration import CalibrationError, calibrate
    from .layout import CharucoSpec
    from .sources import SimBoardSource, SourceError, open_source

    spec = CharucoSpec()
    if views < min_views:
        raise click.UsageError(f"--views {views} is below --min-views {min_views}: the calibration would be refused")
    try:  # (sim: the simulated camera shown the board, where track's sim source shows the wrist's markers)
        src = SimBoardSource(views, interval) if source == "sim" else open_source(source)
    except SourceError as exc:
        raise click.ClickException(str(exc)) from None
    images, names = _collect_board_views(src, spec, views, interval, timeout_s, progress_to_stderr=as_json)
    unreadable = list(getattr(src, "unreadable", []))
    try:
        cal = calibrate(images, spec, min_views=min_views, max_rms_px=max_rms, source=str(source))
    except CalibrationError as exc:
        missing = [names[i] for i in exc.without_board if names[i]]
        where = f"; no board found in {', '.join(missing)}" if missing else ""
        raise click.ClickException(f"calibration refused: {exc}{where}") from None
    try:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        cal.save(out)
    except OSError as exc:
        raise click.ClickException(f"--out {out}: {exc.strerror or exc}") from None
    if as_json:
        click.echo(json.dumps({"out": str(out), "saved": True, "images": len(images), "unreadable": unreadable,
                               "fx_px": cal.fx, "fy_px": cal.fy, "cx_px": cal.cx, "cy_px": cal.cy,
                               "image_size_px": list(cal.image_size), "rms_reprojection_error_px": cal.rms_px,
                               "n_views": cal.n_views, "dist_coeffs": [float(v) for v in cal.dist_coeffs]}))
        return
    click.echo(f"saved {out}: fx {cal.fx:.1f} px, fy {cal.fy:.1f} px, principal point ({cal.cx:.1f}, {cal.cy:.1f}) px, "
               f"RMS reprojection error {cal.rms_px:.3f} px over {cal.n_views} views")


def _collect_board_views(src, spec, views: int, interval: float, timeout_s: float,
                         progress_to_stderr: bool) -> tuple[list, list[str]]:
    """The images to calibrate from: every image of a folder; from a live camera or a video,
    one view showing the board per `interval`, until `views` of them. And each one's file
    name (a folder's; "" for a frame of a camera or video)."""
    from .calibration import detect_board
    from .sources import ImageFolderSource

    images, names = [], []
    timed = not isinstance(src, ImageFolderSource)
    last = -math.inf
    t0 = time.monotonic()
    said = t0
    with src:
        for frame in src:
            if timed:
                now = time.monotonic()
                if now - t0 > timeout_s:
                    raise click.ClickException(f"{len(images)} of {views} board views in {timeout_s:g} s: is the board "
                                               "(wristctl markers) in view and lit? (--timeout to wait longer)")
                if now - said > 5.0:
                    said = now
                    click.echo(f"waiting for the ChArUco board: {len(images)} of {views} views so far", err=True)
                if frame.capture_time - last < interval or detect_board(frame.image, spec) is None:
                    continue
                last = frame.capture_time
                click.echo(f"view {len(images) + 1}/{views}: board found at t {frame.capture_time:.2f} s",
                           err=progress_to_stderr)
            images.append(frame.image)
            names.append("" if timed else src.files[frame.index].name)
            if timed and len(images) >= views:
                break
    for name in getattr(src, "unreadable", []):
        click.echo(f"warning: {name} could not be read as an image: skipped", err=True)
    if timed and len(images) < views:
        click.echo(f"the source ended after {len(images)} of {views} board views", err=True)
    return images, names


def _open_output(path: str, option: str):
    """A text file to write, its folder made if missing; a clear error if it cannot be."""
    try:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        return open(path, "w", newline="", encoding="utf-8")
    except OSError as exc:
        raise click.ClickException(f"{option} {path}: {exc.strerror or exc}") from None


@click.command("markers", epilog="""\b
Example:
  wristctl markers -o sheet      writes sheet.png (300 dpi) and sheet.pdf
""")
@click.option("--out", "-o", default="wristctl-markers", show_default=True, help="Output path without suffix.")
def markers(out):
    """Write the printable marker sheet (PNG and PDF, A4): the base and disc-5 markers at their
    physical size, a 50 mm scale bar and the ChArUco calibration board."""
    from .sheet import write_sheet

    if not out.strip() or out.endswith(("/", os.sep)) or os.path.isdir(out):
        raise click.UsageError(f"--out {out!r}: give a path without suffix, e.g. sheets/wrist (writes sheets/wrist.png "
                               "and .pdf)")
    if out.lower().endswith((".png", ".pdf")):
        out = out[:-4]
    try:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        png, pdf = write_sheet(out)
    except OSError as exc:
        raise click.ClickException(f"--out {out}: {exc.strerror or exc}") from None
    click.echo(f"wrote {png} and {pdf}: print at 100 % and check the 50 mm scale bar")


@click.command("vision", epilog="""\b
Examples:
  wristctl bench vision --json
  wristctl bench vision --frames 2000 --noise 2
""")
@click.option("--frames", type=click.IntRange(min=1), default=600, show_default=True,
              help="Rendered poses (11x11 grid, then random).")
@click.option("--sweep-step", type=FiniteRange(min=0.0), default=0.25, show_default=True,
              help="Plus a dense sweep along each axis at this step, deg (diagonals at 1 deg); 0: none.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--noise", type=FiniteRange(min=0.0), default=0.0, show_default=True, help="Sensor noise sigma, grey levels.")
@click.option("--blur", type=FiniteRange(min=0.0), default=0.0, show_default=True, help="Optical blur sigma, px.")
@click.option("--model-fit/--no-model-fit", default=False, show_default=True, help="Use the joint kinematic refinement.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def bench_vision_cmd(frames, sweep_step, seed, noise, blur, model_fit, as_json):
    """ArUco pipeline at 640x480 on one core: frame rate, latency and angle error."""
    from .bench import bench_vision

    r = bench_vision(n_frames=frames, seed=seed, noise_sigma=noise, blur_sigma_px=blur, kinematic_refinement=model_fit,
                     sweep_step_deg=sweep_step)
    if as_json:
        from ..runs import jsonable

        click.echo(json.dumps(jsonable({"bench": "vision", **r}), allow_nan=False))
        return
    click.echo(f"vision pipeline ({r['method']}, {r['frames']} frames {r['image_px'][0]}x{r['image_px'][1]}, 1 thread): "
               f"{r['fps']:.0f} fps, latency {r['latency_ms']:.2f} ms (p99 {r['latency_p99_ms']:.2f} ms)")
    click.echo(f"angle error: median {r['median_abs_error_deg']:.3f} deg, p99 {r['p99_abs_error_deg']:.3f} deg, "
               f"max {r['max_abs_error_deg']:.3f} deg, lost {r['lost']}")
    if r["sweep_frames"]:
        click.echo(f"of which the axis sweep ({r['sweep_frames']} frames, {r['sweep_step_deg']:g} deg steps): "
                   f"p99 {r['sweep_p99_abs_error_deg']:.3f} deg, max {r['sweep_max_abs_error_deg']:.3f} deg")


__all__ = ["track", "camera", "markers", "bench_vision_cmd"]
if __name__ == "__main__":  # pragma: no cover - lets the commands run before they are registered
    sys.exit(track())
