"""Where the two markers sit, and where the (simulated) camera looks from.

One `MarkerLayout` is used by the renderer (`wristctl.sim.camera`), the tracker and the
printable marker sheet, so marker IDs, dictionary and sizes exist once.

Frames
------
* Wrist base frame (from `wristctl.model.kinematics`): +z along the wrist axis, +x ulnar,
  +y flexion; origin at the centre of the base of the bending section.
* Tip frame: disc 5's centre, rotated by `rotation_from_angles(theta_u, theta_f)`.
* Marker frame (OpenCV ArUco convention): origin at the centre of the black square,
  +x along the printed top edge (left to right), +y up the printed sheet, +z out of the
  printed face towards the viewer. Corners in detection order: top-left, top-right,
  bottom-right, bottom-left = (-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2).

The geometry (defaults below, all in metres and degrees of the mount)
--------------------------------------------------------------------
The camera sits 0.20 m from the point (0, 0, 30 mm) on the wrist axis, in the ulnar (x, z)
half-plane, 30 deg above the base plane: view direction c = (cos 30, 0, sin 30) from the wrist
to the camera; image right = +y (flexion moves the tip to the right of the image), image up =
the projection of +z. With a 640x480 pinhole of focal length 700 px (the default sim
calibration, 49 deg horizontal field of view):

* Disc-5 marker: 16 mm DICT_4X4_50 id 1 on a small flag fixed to disc 5, its centre 10 mm
  towards +x and 10 mm along the tip axis from disc 5's centre, its face normal along c in the
  tip frame (so at zero bend it faces the camera squarely), printed top edge horizontal.
  Why a flag facing c and not a marker flat on the disc: over the +-50 deg x +-50 deg square
  of bends its normal then stays within 67 deg of the line of sight (a flat disc-face marker
  seen along the wrist axis reaches 71 deg + parallax, about 77 deg, at the corners, where a
  60 px ArUco marker is no longer decoded reliably).
* Base marker: 18 mm DICT_4X4_50 id 0 on a fixed bracket beside the wrist base, centre at
  (20, -45, 0) mm, its normal c turned 25 deg about +z away from the camera's line of sight so
  it is seen obliquely (35 deg): an oblique marker has a well-determined orientation, a
  square-on one does not (the two IPPE solutions nearly tie). It is outside the region the
  tip ever sweeps in the image.

Both markers measure 56-75 px across (the longer side) in the rendered 640x480 image over
the whole square of bends, and stay more than 10 px inside the image (tested).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..config import load_config


def _rz(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])


def facing_frame(normal, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation (columns = marker x, y, z axes) of a marker whose face points along `normal`
    and whose printed 'up' is as close to `up` as possible."""
    z = np.asarray(normal, dtype=float)
    z = z / np.linalg.norm(z)
    u = np.asarray(up, dtype=float)
    y = u - np.dot(u, z) * z
    y = y / np.linalg.norm(y)
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


def marker_object_points(size_m: float) -> np.ndarray:
    """The 4 corners of a marker in its own frame, in ArUco detection order (IPPE_SQUARE order)."""
    h = size_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True)
class MarkerLayout:
    """Marker dictionary, IDs, sizes and mounts, plus the sim camera's placement."""

    dictionary: str = "DICT_4X4_50"
    base_id: int = 0
    tip_id: int = 1
    base_size_m: float = 0.018
    tip_size_m: float = 0.016
    section_length_m: float = 0.060
    base_marker_position_m: tuple[float, float, float] = (0.020, -0.045, 0.0)
    base_marker_yaw_deg: float = -25.0
    tip_marker_offset_m: tuple[float, float, float] = (0.010, 0.0, 0.010)
    camera_elevation_deg: float = 30.0
    camera_distance_m: float = 0.20
    camera_target_m: tuple[float, float, float] = (0.0, 0.0, 0.030)
    quiet_zone_cells: int = 1  # white margin around each printed marker, in marker cells

    @property
    def aruco_dictionary(self):
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))

    @property
    def cells(self) -> int:
        """Cells across the black square (bits plus the 1-cell black border on each side)."""
        return int(self.aruco_dictionary.markerSize) + 2

    @property
    def view_direction(self) -> np.ndarray:
        e = math.radians(self.camera_elevation_deg)
        return np.array([math.cos(e), 0.0, math.sin(e)])

    def base_marker_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of the base marker frame in the wrist base frame."""
        rot = _rz(self.base_marker_yaw_deg) @ facing_frame(self.view_direction)
        return rot, np.array(self.base_marker_position_m, dtype=float)

    def tip_marker_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of the disc-5 marker frame in the tip (disc 5) frame."""
        return facing_frame(self.view_direction), np.array(self.tip_marker_offset_m, dtype=float)

    def size_of(self, marker_id: int) -> float:
        return {self.base_id: self.base_size_m, self.tip_id: self.tip_size_m}[marker_id]

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) mapping base-frame points into the sim camera frame (OpenCV: x right, y down, z forward)."""
        c = self.view_direction
        centre = np.array(self.camera_target_m) + self.camera_distance_m * c
        z = -c
        up = np.array([0.0, 0.0, 1.0]) - c[2] * c
        y = -up / np.linalg.norm(up)
        x = np.cross(y, z)
        rot = np.vstack([x, y, z])  # rows: camera axes in base coordinates
        return rot, -rot @ centre

    def marker_image(self, marker_id: int, cell_px: int = 32) -> np.ndarray:
        """The printed tile (uint8, 255 = white): black square plus the white quiet zone."""
        inner = cv2.aruco.generateImageMarker(self.aruco_dictionary, marker_id, self.cells * cell_px)
        q = self.quiet_zone_cells * cell_px
        return cv2.copyMakeBorder(inner, q, q, q, q, cv2.BORDER_CONSTANT, value=255)

    def tile_size_m(self, marker_id: int) -> float:
        return self.size_of(marker_id) * (self.cells + 2 * self.quiet_zone_cells) / self.cells


def default_layout(config=None) -> MarkerLayout:
    """The default layout with the section length taken from the wrist config (one truth)."""
    cfg = config if config is not None else load_config()
    return MarkerLayout(section_length_m=cfg.geometry.section_length_m)


@dataclass(frozen=True)
class CharucoSpec:
    """The calibration board: printed on the marker sheet at this physical size.

    A different dictionary from the wrist markers, so the board never reads as a wrist marker.
    """

    squares_x: int = 7
    squares_y: int = 5
    square_m: float = 0.025
    marker_m: float = 0.018
    dictionary: str = "DICT_5X5_100"

    def board(self):
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_m, self.marker_m, d)

    @property
    def size_m(self) -> tuple[float, float]:
        return self.squares_x * self.square_m, self.squares_y * self.square_m

    def image(self, px_per_square: int = 100) -> np.ndarray:
        w, h = self.squares_x * px_per_square, self.squares_y * px_per_square
        return self.board().generateImage((w, h), marginSize=0, borderBits=1)
