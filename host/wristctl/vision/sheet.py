"""The printable marker sheet: both wrist markers at their physical size, a 50 mm scale bar
to check the printer's scaling, and the ChArUco calibration board. A4 portrait, PNG
(300 dpi) and PDF from the same matplotlib figure drawn in millimetres.

Print at 100 % ("actual size", no "fit to page") and measure the scale bar: marker sizes
are the black squares' side lengths, which the tracker assumes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .layout import CharucoSpec, MarkerLayout, default_layout

A4_MM = (210.0, 297.0)
SCALE_BAR_MM = 50.0


def _image(ax, img: np.ndarray, x_mm: float, y_mm: float, w_mm: float, h_mm: float) -> None:
    """Draw a grey image with its top-left corner at (x, y) mm (y measured down from the top)."""
    ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="nearest",
              extent=(x_mm, x_mm + w_mm, y_mm + h_mm, y_mm))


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
        _image(ax, lay.marker_image(mid), x, y, tile, tile)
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
    _image(ax, board.image(px_per_square=120), gx, gy, bw, bh)
    ax.text(gx, gy + bh + 4, (f"ChArUco calibration board: {board.squares_x} x {board.squares_y} squares of "
                              f"{board.square_m * 1000:.1f} mm, markers {board.marker_m * 1000:.1f} mm, {board.dictionary}.\n"
                              "Glue it flat to a rigid card; 'wristctl camera calibrate' needs views from many tilts."), **txt)
    png, pdf = (prefix.with_name(prefix.name + ext) for ext in (".png", ".pdf"))  # (a dot in the name stays)
    fig.savefig(png, dpi=dpi)
    fig.savefig(pdf)
    plt.close(fig)
    return png, pdf
