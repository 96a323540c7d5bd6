"""The rendered camera: what the camera would see of the two markers for a given bend.

Markers are placed by the wrist kinematics (`tip_position`, `rotation_from_angles`) and the
`MarkerLayout`; each planar texture (cv2.aruco's own marker image with its white quiet
zone, or a ChArUco board) is drawn by inverse mapping: every output pixel, supersampled, is
undistorted to a ray with the calibration's intrinsics, intersected with the marker plane,
and looked up in the texture; the supersamples are then averaged (anti-aliasing), so corner
positions are unbiased to a few hundredths of a pixel. Effects (lighting, optical blur,
motion blur over the exposure, sensor noise) are applied in that physical order, all
deterministic for a given seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..model.kinematics import rotation_from_angles, tip_position
from ..vision.calibration import Calibration, default_calibration
from ..vision.layout import MarkerLayout, default_layout


@dataclass(frozen=True)
class Effects:
    """Image degradations. Intensities are in grey levels of 0..255."""

    blur_sigma_px: float = 0.0  # optical defocus (Gaussian)
    noise_sigma: float = 0.0  # sensor noise (Gaussian, per pixel)
    gain: float = 1.0  # global lighting change (multiplies the scene)
    offset: float = 0.0  # ambient light added to the scene
    gradient: float = 0.0  # left-to-right lighting ramp: gain goes from 1-g to 1+g
    motion_rad: tuple[float, float] = (0.0, 0.0)  # bend change (ulnar, flexion) during the exposure
    motion_samples: int = 8  # sub-renders averaged over the exposure when moving


@dataclass
class Plane:
    """A textured rectangle: texture (float 0..1), physical size, pose in the camera frame."""

    texture: np.ndarray
    width_m: float
    height_m: float
    rot: np.ndarray  # plane frame -> camera frame (plane x right, y up, z out of the face)
    trans: np.ndarray  # plane centre in the camera frame

    @property
    def depth(self) -> float:
        return float(self.trans[2])


class CameraRenderer:
    """Renders 8-bit grey images (height x width of the calibration) of the wrist's markers."""

    def __init__(
        self,
        layout: MarkerLayout | None = None,
        calibration: Calibration | None = None,
        camera_pose: tuple[np.ndarray, np.ndarray] | None = None,
        seed: int = 0,
        supersample: int = 4,
        background: float = 140.0,
        black: float = 25.0,
        white: float = 225.0,
    ) -> None:
        self.layout = layout or default_layout()
        self.calibration = calibration or default_calibration()
        self.camera_pose = camera_pose or self.layout.camera_pose()
        self.rng = np.random.default_rng(seed)
        self.ss = int(supersample)
        self.background = background
        self.black, self.white = black, white
        self._tiles = {i: self._tile(i) for i in (self.layout.base_id, self.layout.tip_id)}

    def _tile(self, marker_id: int) -> np.ndarray:
        img = self.layout.marker_image(marker_id).astype(np.float32) / 255.0
        return img

    # -- geometry -------------------------------------------------------------------------
    def marker_poses(self, theta_u: float, theta_f: float) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Pose (R, t) in the camera frame of each marker frame, for the bend (theta_u, theta_f)."""
        lay = self.layout
        rc, tc = self.camera_pose
        rb, tb = lay.base_marker_pose()
        rt_m, tt_m = lay.tip_marker_pose()
        r_tip = rotation_from_angles(theta_u, theta_f)
        p_tip = tip_position(theta_u, theta_f, lay.section_length_m)
        r_t = r_tip @ rt_m
        t_t = p_tip + r_tip @ tt_m
        return {lay.base_id: (rc @ rb, rc @ tb + tc), lay.tip_id: (rc @ r_t, rc @ t_t + tc)}

    def marker_corners(self, theta_u: float, theta_f: float) -> dict[int, np.ndarray]:
        """True image corners (4x2, ArUco order) of each marker: the ground truth for tests."""
        from ..vision.layout import marker_object_points

        out = {}
        cal = self.calibration
        for mid, (r, t) in self.marker_poses(theta_u, theta_f).items():
            obj = marker_object_points(self.layout.size_of(mid))
            pts, _ = cv2.projectPoints(obj, cv2.Rodrigues(r)[0], t, cal.camera_matrix, cal.dist_coeffs)
            out[mid] = pts.reshape(4, 2)
        return out

    def marker_planes(self, theta_u: float, theta_f: float, hide: tuple[int, ...] = ()) -> list[Plane]:
        planes = []
        for mid, (r, t) in self.marker_poses(theta_u, theta_f).items():
            if mid in hide:
                continue
            s = self.layout.tile_size_m(mid)
            planes.append(Plane(self._tiles[mid], s, s, r, t))
        return planes

    # -- rendering ------------------------------------------------------------------------
    def render(self, theta_u: float, theta_f: float, effects: Effects = Effects(), hide: tuple[int, ...] = ()) -> np.ndarray:
        """The camera image for the bend (rad). `hide` leaves out markers by ID."""
        du, df = effects.motion_rad
        if du or df:
            n = max(2, effects.motion_samples)
            acc = np.zeros(self._shape(), np.float32)
            for k in range(n):
                a = (k + 0.5) / n - 0.5
                acc += self._scene(self.marker_planes(theta_u + a * du, theta_f + a * df, hide))
            scene = acc / n
        else:
            scene = self._scene(self.marker_planes(theta_u, theta_f, hide))
        return self.finish(scene, effects)

    def render_planes(self, planes: list[Plane], effects: Effects = Effects()) -> np.ndarray:
        return self.finish(self._scene(planes), effects)

    def _shape(self) -> tuple[int, int]:
        w, h = self.calibration.image_size
        return h, w

    def _scene(self, planes: list[Plane]) -> np.ndarray:
        """Radiance image (float grey levels) before any effect; far planes painted first."""
        img = np.full(self._shape(), self.background, np.float32)
        for p in sorted(planes, key=lambda q: -q.depth):
            self._paint(img, p)
        return img

    def finish(self, scene: np.ndarray, effects: Effects) -> np.ndarray:
        img = scene.astype(np.float32)
        h, w = img.shape
        if effects.gradient:
            ramp = np.linspace(1 - effects.gradient, 1 + effects.gradient, w, dtype=np.float32)
            img = img * ramp[None, :]
        img = img * effects.gain + effects.offset
        if effects.blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), effects.blur_sigma_px)
        if effects.noise_sigma > 0:
            img = img + self.rng.normal(0.0, effects.noise_sigma, img.shape).astype(np.float32)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def _paint(self, img: np.ndarray, p: Plane) -> None:
        cal = self.calibration
        k, d = cal.camera_matrix, np.asarray(cal.dist_coeffs, float)
        normal = p.rot[:, 2]
        if np.dot(normal, -p.trans) <= 0:  # seen from behind: the bracket hides the print
            return
        hw, hh = p.width_m / 2, p.height_m / 2
        corners = np.array([[-hw, hh, 0], [hw, hh, 0], [hw, -hh, 0], [-hw, -hh, 0]])
        cam = corners @ p.rot.T + p.trans
        if np.any(cam[:, 2] <= 1e-6):
            return
        proj, _ = cv2.projectPoints(corners, cv2.Rodrigues(p.rot)[0], p.trans, k, d)
        proj = proj.reshape(-1, 2)
        h, w = img.shape
        x0, y0 = max(int(math.floor(proj[:, 0].min())) - 2, 0), max(int(math.floor(proj[:, 1].min())) - 2, 0)
        x1, y1 = min(int(math.ceil(proj[:, 0].max())) + 3, w), min(int(math.ceil(proj[:, 1].max())) + 3, h)
        if x1 <= x0 or y1 <= y0:
            return
        ss = self.ss
        shape = ((y1 - y0) * ss, (x1 - x0) * ss)
        th, tw = p.texture.shape
        # texture (u, v) pixel <- plane (x, y) <- normalised ray; homography [r1 r2 t] inverted
        hom_inv = np.linalg.inv(np.column_stack([p.rot[:, 0], p.rot[:, 1], p.trans]))
        to_tex = np.array([[tw / p.width_m, 0, hw * tw / p.width_m - 0.5],
                           [0, -th / p.height_m, hh * th / p.height_m - 0.5], [0, 0, 1]]) @ hom_inv
        if np.any(d != 0):
            xs = x0 + (np.arange(shape[1]) + 0.5) / ss - 0.5
            ys = y0 + (np.arange(shape[0]) + 0.5) / ss - 0.5
            gx, gy = np.meshgrid(xs, ys)
            pix = np.stack([gx.ravel(), gy.ravel()], axis=1)
            norm = cv2.undistortPoints(
                pix.reshape(-1, 1, 2), k, d, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
            ).reshape(-1, 2)
            q = np.column_stack([norm, np.ones(len(norm))]) @ to_tex.T
            mu = (q[:, 0] / q[:, 2]).reshape(shape).astype(np.float32)
            mv = (q[:, 1] / q[:, 2]).reshape(shape).astype(np.float32)
            val = cv2.remap(p.texture, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            a = cv2.remap(np.ones_like(p.texture), mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        else:
            # supersampled ROI pixel -> image pixel -> normalised coordinates
            roi_to_norm = np.array([[1 / k[0, 0], 0, -k[0, 2] / k[0, 0]], [0, 1 / k[1, 1], -k[1, 2] / k[1, 1]], [0, 0, 1]]) @ \
                np.array([[1 / ss, 0, x0 + 0.5 / ss - 0.5], [0, 1 / ss, y0 + 0.5 / ss - 0.5], [0, 0, 1]])
            m = to_tex @ roi_to_norm
            flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
            val = cv2.warpPerspective(p.texture, m, (shape[1], shape[0]), flags=flags, borderMode=cv2.BORDER_REPLICATE)
            a = cv2.warpPerspective(np.ones_like(p.texture), m, (shape[1], shape[0]), flags=flags,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        val = self.black + (self.white - self.black) * val
        a_px = a.reshape(y1 - y0, ss, x1 - x0, ss).mean(axis=(1, 3))
        v_px = (val * a).reshape(y1 - y0, ss, x1 - x0, ss).mean(axis=(1, 3))
        roi = img[y0:y1, x0:x1]
        img[y0:y1, x0:x1] = roi * (1 - a_px) + v_px


def board_plane(spec, rvec, tvec, px_per_square: int = 100) -> Plane:
    """A ChArUco board as a Plane; (rvec, tvec) is the pose of the board's top-left corner
    (OpenCV board frame: x right, y down the printed board, z into the board), as
    calibrateCamera and matchImagePoints use it."""
    tex = spec.image(px_per_square).astype(np.float32) / 255.0
    w, h = spec.size_m
    r_board = cv2.Rodrigues(np.asarray(rvec, float))[0]
    # plane frame (x right, y up, z out of face) in board-frame coordinates: y and z flip
    flip = np.diag([1.0, -1.0, -1.0])
    rot = r_board @ flip
    centre = r_board @ np.array([w / 2, h / 2, 0.0]) + np.asarray(tvec, float).ravel()
    return Plane(tex, w, h, rot, centre)


def charuco_views(calibration: Calibration, n: int, seed: int = 0, spec=None, noise_sigma: float = 1.0,
                  max_tilt_rad: float = 0.55, distance_m: tuple[float, float] = (0.22, 0.30)) -> list[np.ndarray]:
    """n rendered views of the ChArUco board at random tilts and distances, for calibration tests and demos."""
    from ..vision.layout import CharucoSpec

    spec = spec or CharucoSpec()
    r = CameraRenderer(calibration=calibration, supersample=2, seed=seed)
    w, h = spec.size_m
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        rv = np.array([rng.uniform(-max_tilt_rad, max_tilt_rad), rng.uniform(-max_tilt_rad, max_tilt_rad), rng.uniform(-0.3, 0.3)])
        rot = cv2.Rodrigues(rv)[0]
        centre = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.02, 0.02), rng.uniform(*distance_m)])
        t = centre - rot @ np.array([w / 2, h / 2, 0.0])
        out.append(r.render_planes([board_plane(spec, rv, t)], Effects(noise_sigma=noise_sigma)))
    return out
