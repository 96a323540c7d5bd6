"""The printable marker sheet: both wrist markers at their physical size, a 50 mm scale bar
to check the printer's scaling, and the ChArUco calibration board. A4 portrait, PNG
(300 dpi) and a vector PDF from the same matplotlib figure drawn in millimetres.

Print at 100 % ("actual size", no "fit to page") and measure the scale bar: marker sizes
are the black squares' side lengths, which the tracker assumes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .layout import CharucoSpec, MarkerLayout, default_layout

A4_MM = (210.0, 297.0)
SCALE_BAR_MM = 50.0


def _black_rectangles(img: np.ndarray) -> list[tuple[int, int, int, int]]:
    """The black pixels of img as rectangles (col, row, width, height): each row's runs, a run
    that repeats in the next rows grown downwards."""
    black = np.asarray(img) < 128
    done: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}  # (first col, end col) -> first row
    for r in range(black.shape[0] + 1):
        runs = set()
        if r < black.shape[0]:
            edges = np.flatnonzero(np.diff(np.concatenate(([0], black[r].astype(np.int8), [0]))))
            runs = set(zip(edges[::2].tolist(), edges[1::2].tolist()))
        for run in [k for k in open_runs if k not in runs]:
            r0 = open_runs.pop(run)
            done.append((run[0], r0, run[1] - run[0], r - r0))
        for run in runs:
            open_runs.setdefault(run, r)
    return done


def _image(ax, img: np.ndarray, x_mm: float, y_mm: float, w_mm: float, h_mm: float) -> None:
    """Draw a black-and-white image as vector rectangles, its top-left corner at (x, y) mm (y
    measured down from the top): the PDF prints sharp edges at any printer resolution. One
    compound path, so that a viewer's anti-aliasing shows no seams between the rectangles."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    sx, sy = w_mm / img.shape[1], h_mm / img.shape[0]
    verts, codes = [], []
    for c, r, w, h in _black_rectangles(img):
        x0, y0, x1, y1 = x_mm + c * sx, y_mm + r * sy, x_mm + (c + w) * sx, y_mm + (r + h) * sy
        verts += [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
        codes += [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY]
    if verts:
        ax.add_patch(PathPatch(MplPath(verts, codes), facecolor="black", edgecolor="none", linewidth=0))


def write_sheet(prefix: str | Path, layout: MarkerLayout | None = None, board: CharucoSpec = CharucoSpec(),
                dpi: int = 300) -> tuple[Path, Path]:
    """Writes PREFIX.png and PREFIX.pdf; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lay = layout or default_layout()
    prefix = Path(prefix)
    w_mm, h_mm = A4_MM
    fig = plt.figure(figsize=(w_mm / 25.4, h_mm / 25.4))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, w_mm)
    ax.set_ylim(h_mm, 0)
    ax.set_axis_off()
    txt = dict(fontsize=8, family="sans-serif", va="top")
    ax.text(15, 10, "wristctl marker sheet - print at 100 % (actual size), then check the scale bar", fontsize=10, va="top")

    y = 22.0
    x = 15.0
    for mid, name, where in ((lay.base_id, "base marker", "fixed bracket beside the wrist base"),
                             (lay.tip_id, "disc-5 marker", "flag on disc 5")):
        tile = lay.tile_size_m(mid) * 1000.0
        _image(ax, lay.marker_image(mid, cell_px=1), x, y, tile, tile)
        ax.text(x, y + tile + 3, f"{name}: {lay.dictionary} id {mid}\nblack square {lay.size_of(mid) * 1000:.1f} mm\n{where}", **txt)
        x += tile + 30.0
    # scale bar, 50 mm, with 10 mm ticks
    bx, by = x + 5.0, y + 8.0
    ax.plot([bx, bx + SCALE_BAR_MM], [by, by], color="black", linewidth=2, solid_capstyle="butt")
    for k in range(6):
        ax.plot([bx + 10 * k, bx + 10 * k], [by - 2.5, by + 2.5], color="black", linewidth=0.8)
    ax.text(bx, by + 5, f"scale bar: {SCALE_BAR_MM:.0f} mm (ticks every 10 mm)", **txt)

    bw, bh = (v * 1000.0 for v in board.size_m)
    gy = 95.0
    gx = (w_mm - bw) / 2
    # (350 px a square puts every marker cell edge on a pixel edge: 25 mm squares, 18 mm markers
    # of 7 cells: 252 px, 36 a cell, margins of 49)
    _image(ax, board.image(px_per_square=350), gx, gy, bw, bh)
    ax.text(gx, gy + bh + 4, (f"ChArUco calibration board: {board.squares_x} x {board.squares_y} squares of "
                              f"{board.square_m * 1000:.1f} mm, markers {board.marker_m * 1000:.1f} mm, {board.dictionary}.\n"
                              "Glue it flat to a rigid card; 'wristctl camera calibrate' needs views from many tilts."), **txt)
    png, pdf = (prefix.with_name(prefix.name + ext) for ext in (".png", ".pdf"))  # (a dot in the name stays)
    fig.savefig(png, dpi=dpi)
    fig.savefig(pdf)
    plt.close(fig)
    return png, pdf
