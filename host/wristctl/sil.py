"""The firmware engine: the firmware core (native build) driving the C++ plant in lockstep.

`run_firmware` is the SIL twin of `wristctl.sim.engine.run_reference`: the same trajectory,
config and plant options, the same `RunResult`, but the controller is the fixed-point
firmware (estimator, control law, actuation) and it reaches the plant only through its step
targets per motor -> spool positions -> tendon tensions. The camera model decides what the
firmware sees: `ideal` (the true angle every tick, no latency, no noise) or `realistic`
(60 Hz, 30 ms latency, 0.1 deg noise by default; each changeable).

The native library is built by the package's install (setup.py) and loaded with ctypes.
"""
from __future__ import annotations

import ctypes
import importlib.machinery
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .config import WristConfig
from .firmware import tables as fwtables
from .model.kinematics import TENDONS
from .sim.engine import RunResult
from .sim.plant import GRAVITY_DEFAULT, TENDON_ORDER, PlantOptions
from .trajectories import Trajectory, get_trajectory

CONTROLLERS = tuple(fwtables.CONTROLLER_IDS)  # smc-paper, smc-sgn, smc, pid
DEFAULT_CONTROLLER = "smc"
# RK4 steps per 1 ms tick. One is enough: the plant's fastest mode (the tendons' stiffness through
# the geometry, about 19 rad/s) is slow next to 1 kHz, and each substep sees the mean of the
# motors' step staircase over it. Driven open loop by a recorded 6 s ulnar-30 step sequence, the
# angle differs from scipy's DOP853 (rtol 1e-12, exact staircase) by at most 5e-6 rad with 1
# substep (1.3e-6 with 2, 5e-8 with 10), a hundredth of one microstep's effect (~5e-4 rad) and
# below the camera's noise (1.7e-3 rad); closed loop the runs differ by step flips, not by this.
DEFAULT_SUBSTEPS = 1


class NativeLibraryError(RuntimeError):
    """The native library is missing or does not match this package."""


@dataclass(frozen=True)
class CameraModel:
    """What the firmware's camera delivers. ideal: the true angle every tick, no latency or noise."""

    ideal: bool = False
    rate_hz: float = 60.0
    latency_s: float = 0.030
    noise_deg: float = 0.1
    phase_s: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        if not self.ideal:
            if not (0.5 <= self.rate_hz <= 1000.0):
                raise ValueError(f"camera rate {self.rate_hz} Hz is out of range 0.5 .. 1000")
            if not (0.0 <= self.latency_s <= 0.060):
                raise ValueError(f"camera latency {self.latency_s * 1e3:g} ms is out of range 0 .. 60 ms (the firmware keeps 62 ms of history)")
            if not (0.0 <= self.noise_deg <= 10.0):
                raise ValueError(f"camera noise {self.noise_deg} deg is out of range 0 .. 10")

    @property
    def effective_rate_hz(self) -> float:
        return 1000.0 if self.ideal else self.rate_hz


CAMERAS = {
    "ideal": CameraModel(ideal=True),
    "realistic": CameraModel(),
}


def camera_model(camera: str | CameraModel, **changes) -> CameraModel:
    """A named camera ("ideal", "realistic") or a CameraModel, with fields changed (None = keep)."""
    if isinstance(camera, str):
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}; known: {', '.join(CAMERAS)}")
        camera = CAMERAS[camera]
    changes = {k: v for k, v in changes.items() if v is not None}
    return replace(camera, **changes) if changes else camera


# ---- the native library ---------------------------------------------------------------------------
class _Plant(ctypes.Structure):
    _fields_ = [
        ("m", ctypes.c_double), ("c", ctypes.c_double), ("k", ctypes.c_double),
        ("fc", ctypes.c_double), ("ws", ctypes.c_double),
        ("r", ctypes.c_double), ("L", ctypes.c_double), ("n", ctypes.c_int),
        ("kt", ctypes.c_double), ("pre", ctypes.c_double),
        ("payload", ctypes.c_double), ("grav", ctypes.c_double * 3),
        ("cos_a", ctypes.c_double * 4), ("sin_a", ctypes.c_double * 4),
    ]


class _Camera(ctypes.Structure):
    _fields_ = [
        ("ideal", ctypes.c_int), ("rate_hz", ctypes.c_double), ("latency_s", ctypes.c_double),
        ("noise_rad", ctypes.c_double), ("phase_s", ctypes.c_double), ("seed", ctypes.c_uint64),
    ]


_P = ctypes.c_void_p


class _Sil(ctypes.Structure):
    _fields_ = [
        ("controller", ctypes.c_int), ("substeps", ctypes.c_int), ("n", ctypes.c_int), ("axes", ctypes.c_int),
        ("steps_per_m", ctypes.c_double),
        ("params", _P), ("nparams", ctypes.c_int),
        ("tanh", _P), ("dl", _P), ("tmb", _P),
        ("ref_pos", _P), ("ref_vel", _P), ("ref_acc", _P),
        ("theta", _P), ("omega", _P), ("u", _P), ("u_plant", _P), ("sigma", _P), ("measured", _P),
        ("estimate", _P), ("est_omega", _P), ("tensions", _P), ("tensions_cmd", _P), ("steps", _P),
        ("flags", _P), ("actuation_delay", ctypes.c_int),
    ]


_LIB: ctypes.CDLL | None = None


def library_path() -> Path:
    here = Path(__file__).resolve().parent
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        p = here / f"_wristsim{suffix}"
        if p.exists():
            return p
    raise NativeLibraryError(
        f"the native library _wristsim is not built in {here}: run scripts/setup.sh "
        "(or `.venv/bin/python -m pip install -e .`)"
    )


# What setup.py compiles into the library (the core, firmware/native's board layer, sim/'s plant),
# under the checkout this package runs from (an editable install; an installed wheel has none)
SOURCE_ROOT = Path(__file__).resolve().parents[2]
NATIVE_SOURCES = ("firmware/core", "firmware/native", "sim")
REBUILD = ".venv/bin/pip install -e . --no-deps (or make setup)"


def stale_sources(library: Path, root: Path) -> list[Path]:
    """The C++ sources under `root` (a source checkout) changed since `library` was built, newest
    first; [] when the package is not run from a checkout (an installed wheel has none)."""
    if not (root / "setup.py").is_file():
        return []
    built = library.stat().st_mtime
    newer = [p for d in NATIVE_SOURCES for p in (root / d).glob("*") if p.suffix in (".cpp", ".h")
             and p.stat().st_mtime > built]
    return sorted(newer, key=lambda p: p.stat().st_mtime, reverse=True)


def warn_if_stale(library: Path, root: Path) -> None:
    """One line on stderr when the library is older than its sources: `wristctl sim` and `--port sim`
    would run the firmware as it was, not as it is (`--port pil` rebuilds the AVR image itself)."""
    newer = stale_sources(library, root)
    if newer:
        more = f" and {len(newer) - 1} more" if len(newer) > 1 else ""
        sys.stderr.write(f"wristctl: warning: the native library {library.name} is older than "
                         f"{newer[0].relative_to(root)}{more}: the simulated firmware is the one last built; "
                         f"rebuild it: {REBUILD}\n")


def lib() -> ctypes.CDLL:
    """The loaded native library, with its function signatures declared."""
    global _LIB
    if _LIB is not None:
        return _LIB
    path = library_path()
    warn_if_stale(path, SOURCE_ROOT)
    L = ctypes.CDLL(str(path))
    i32, i16, u32 = ctypes.c_int32, ctypes.c_int16, ctypes.c_uint32
    sig = {
        "wr_config_hash": ([], ctypes.c_char_p),
        "wr_config_name": ([], ctypes.c_char_p),
        "wr_param_count": ([], ctypes.c_int),
        "wr_step_plan_ahead": ([], ctypes.c_int),
        "wr_sizeof_sil": ([], ctypes.c_int),
        "wr_sizeof_plant": ([], ctypes.c_int),
        "wr_sizeof_camera": ([], ctypes.c_int),
        "wr_default_params": ([_P], None),
        "wr_fx_add": ([i32, i32], i32),
        "wr_fx_sub": ([i32, i32], i32),
        "wr_fx_neg": ([i32], i32),
        "wr_fx_mulk": ([i32, i16, ctypes.c_int], i32),
        "wr_fx_mulf": ([i32, i16, ctypes.c_int], i32),
        "wr_fx_rshr": ([i32, ctypes.c_int], i32),
        "wr_fx_shl": ([i32, ctypes.c_int], i32),
        "wr_fx_mul_wide_28_24_24": ([i32, i32], i32),
        "wr_tanh_q16": ([i32, _P], i32),
        "wr_tmb_angle": ([i32, _P, ctypes.c_int], i32),
        "wr_tendon_dl": ([i32, i32, _P, ctypes.c_int, _P], None),
        "wr_law_new": ([ctypes.c_int, _P], _P),
        "wr_law_free": ([_P], None),
        "wr_law_step": ([_P, _P, _P], None),
        "wr_est_new": ([_P], _P),
        "wr_est_free": ([_P], None),
        "wr_est_predict": ([_P, i32], None),
        "wr_est_correct": ([_P, i32, u32], ctypes.c_int),
        "wr_est_state": ([_P, _P], None),
        "wr_ctl_new": ([ctypes.c_int, _P, _P, _P, _P], _P),
        "wr_ctl_free": ([_P], None),
        "wr_ctl_tick": ([_P, _P, _P], None),
        "wr_sil_run": ([ctypes.POINTER(_Plant), ctypes.POINTER(_Camera), ctypes.POINTER(_Sil)], ctypes.c_int),
        "wr_plant_dl": ([ctypes.POINTER(_Plant), ctypes.c_double, ctypes.c_double, _P], None),
        "wr_plant_tensions": ([ctypes.POINTER(_Plant), _P, _P, _P], None),
        "wr_plant_derivative": ([ctypes.POINTER(_Plant), _P, _P, _P], None),
        "wr_plant_derivative_tendon": ([ctypes.POINTER(_Plant), _P, _P, _P], None),
        "wr_plant_rk4": ([ctypes.POINTER(_Plant), _P, _P, ctypes.c_double, ctypes.c_int], None),
    }
    for name, (args, res) in sig.items():
        f = getattr(L, name)
        f.argtypes = args
        f.restype = res
    for name, struct in (("wr_sizeof_sil", _Sil), ("wr_sizeof_plant", _Plant), ("wr_sizeof_camera", _Camera)):
        if getattr(L, name)() != ctypes.sizeof(struct):
            raise NativeLibraryError(f"{library_path().name}: {name} does not match wristctl.sil; rebuild (scripts/setup.sh)")
    if L.wr_param_count() != len(fwtables.PARAMS):
        raise NativeLibraryError("the native library's parameter block does not match wristctl.firmware.tables; rebuild (scripts/setup.sh)")
    _LIB = L
    return L


def ptr(a: np.ndarray | None):
    return None if a is None else a.ctypes.data_as(ctypes.c_void_p)


def plant_struct(cfg: WristConfig, options: PlantOptions | None = None) -> _Plant:
    """The C plant's parameters, exactly those of wristctl.sim.plant.Plant(cfg, options)."""
    o = options or PlantOptions()
    if o.stiffness_scale <= 0 or not math.isfinite(o.stiffness_scale):
        raise ValueError(f"stiffness scale {o.stiffness_scale} must be a positive number")
    if o.payload_kg < 0:
        raise ValueError(f"payload {o.payload_kg} kg must not be negative")
    d, g, a = cfg.dynamics, cfg.geometry, cfg.actuation
    p = _Plant()
    p.m, p.c, p.k = d.effective_inertia_kg, d.damping_n_s_per_rad, d.stiffness_n_per_rad * o.stiffness_scale
    p.fc = d.coulomb_friction_n if o.coulomb_friction_n is None else o.coulomb_friction_n
    p.ws = d.friction_smoothing_rad_s
    p.r, p.L, p.n = g.tendon_radius_m, g.section_length_m, g.disc_count
    p.kt, p.pre = a.tendon_stiffness_n_per_m, a.pretension_n
    p.payload = o.payload_kg
    p.grav[:] = tuple(o.gravity_m_s2 if o.gravity_m_s2 is not None else GRAVITY_DEFAULT)
    p.cos_a[:] = [math.cos(TENDONS[i]) for i in TENDON_ORDER]
    p.sin_a[:] = [math.sin(TENDONS[i]) for i in TENDON_ORDER]
    return p


def _camera_struct(cam: CameraModel) -> _Camera:
    c = _Camera()
    c.ideal = 1 if cam.ideal else 0
    c.rate_hz, c.latency_s = cam.rate_hz, cam.latency_s
    c.noise_rad = math.radians(cam.noise_deg)
    c.phase_s, c.seed = cam.phase_s, cam.seed
    return c


@dataclass
class _Prepared:
    plant: _Plant
    camera: _Camera
    sil: _Sil
    keep: list
    out: dict
    n: int


def _prepare(cfg, traj, controller, gains, plant_options, cam, substeps, observer, axes=2, record=None,
             actuation_delay=0) -> _Prepared:
    if controller not in fwtables.CONTROLLER_IDS:
        raise ValueError(f"unknown firmware controller {controller!r}; known: {', '.join(CONTROLLERS)}")
    if not (1 <= substeps <= 1000):
        raise ValueError(f"substeps {substeps} out of range 1 .. 1000")
    fw = fwtables.derive(cfg, controller, gains, camera_rate_hz=cam.effective_rate_hz, observer=observer)
    n = int(round(traj.duration_s / fwtables.DT_S)) + 1
    t = np.arange(n) * fwtables.DT_S
    pos, vel, acc = (np.ascontiguousarray(a, dtype=np.float64) for a in traj.evaluate(t))
    params = np.ascontiguousarray(fw.params_array(), dtype=np.int32)
    tanh = np.ascontiguousarray(fw.tanh, dtype=np.uint16)
    dl = np.ascontiguousarray(fw.dl.ravel(), dtype=np.int16)
    tmb = np.ascontiguousarray(fw.tmb, dtype=np.int32)
    out = {
        "theta": np.zeros((n, 2)), "omega": np.zeros((n, 2)), "u": np.zeros((n, 2)), "u_plant": np.zeros((n, 2)),
        "sigma": np.zeros((n, 2)), "measured": np.zeros((n, 2)), "estimate": np.zeros((n, 2)),
        "est_omega": np.zeros((n, 2)), "tensions": np.zeros((n, 4)), "tensions_cmd": np.zeros((n, 4)),
        "steps": np.zeros((n, 4), dtype=np.int32), "flags": np.zeros(n, dtype=np.uint8),
    }
    s = _Sil()
    s.controller = fwtables.CONTROLLER_IDS[controller]
    s.substeps = substeps
    s.n = n
    s.axes = axes
    s.actuation_delay = actuation_delay
    s.steps_per_m = cfg.actuation.steps_per_m
    s.params, s.nparams = ptr(params), len(params)
    s.tanh, s.dl, s.tmb = ptr(tanh), ptr(dl), ptr(tmb)
    s.ref_pos, s.ref_vel, s.ref_acc = ptr(pos), ptr(vel), ptr(acc)
    if record is not None:  # record only these series (the others stay unwritten)
        out = {k: v for k, v in out.items() if k in record}
    for k, arr in out.items():
        arr.fill(0)  # touch the pages now, not inside the timed loop
        setattr(s, k, ptr(arr))
    out["t"], out["ref"] = t, pos
    return _Prepared(plant_struct(cfg, plant_options), _camera_struct(cam), s, [params, tanh, dl, tmb, pos, vel, acc], out, n)


def _run(prep: _Prepared) -> None:
    rc = lib().wr_sil_run(ctypes.byref(prep.plant), ctypes.byref(prep.camera), ctypes.byref(prep.sil))
    if rc == 2:
        raise FloatingPointError("the plant diverged in the firmware engine")
    if rc != 0:
        raise ValueError(f"wr_sil_run refused its arguments (code {rc})")


def mega_actuation_delay() -> int:
    """Ticks the ATmega2560 moves its motors later than the tick after their targets' (it plans
    its step windows ahead: firmware/core/stepper.h kStepPlanAhead)."""
    return int(lib().wr_step_plan_ahead())


def run_firmware(
    cfg: WristConfig,
    traj: Trajectory,
    controller: str = DEFAULT_CONTROLLER,
    gains: dict[str, float] | None = None,
    plant_options: PlantOptions | None = None,
    camera: str | CameraModel = "ideal",
    substeps: int = DEFAULT_SUBSTEPS,
    observer: dict[str, float] | None = None,
    actuation_delay: int = 0,
) -> RunResult:
    """Run the firmware core against the C++ plant; the same RunResult as run_reference.

    gains override the config's gains of `controller`; observer overrides the estimator's
    per-sample gains {"l1", "l2"} (default: chosen for the camera's rate). actuation_delay:
    ticks the motors move later than the tick after their targets' (0: the ideal board;
    mega_actuation_delay(): the ATmega2560's, as its twin `wristctl vdev` does).
    """
    if not 0 <= actuation_delay <= 2:
        raise ValueError(f"actuation_delay {actuation_delay} out of range 0 .. 2 ticks")
    cam = camera_model(camera)
    prep = _prepare(cfg, traj, controller, gains, plant_options, cam, substeps, observer,
                    actuation_delay=actuation_delay)
    _run(prep)
    o = prep.out
    steps_per_m = cfg.actuation.steps_per_m
    return RunResult(
        t=o["t"], ref=o["ref"], theta=o["theta"], omega=o["omega"], u=o["u"], sigma=o["sigma"],
        measured=o["measured"], estimate=o["estimate"], tensions=o["tensions"], motor_steps=o["steps"].astype(float),
        info={
            "engine": "firmware", "controller": controller, "dt_s": fwtables.DT_S, "substeps": substeps,
            "camera": {"ideal": cam.ideal, "rate_hz": cam.effective_rate_hz, "latency_s": 0.0 if cam.ideal else cam.latency_s,
                       "noise_deg": 0.0 if cam.ideal else cam.noise_deg, "seed": cam.seed},
            "config_hash": cfg.hash, "steps_per_m": steps_per_m,
            "est_omega": o["est_omega"], "u_plant": o["u_plant"], "tensions_cmd": o["tensions_cmd"], "flags": o["flags"],
        },
    )


def bench_sil(cfg: WristConfig | None = None, simulated_s: float = 60.0, controller: str = DEFAULT_CONTROLLER,
              substeps: int = DEFAULT_SUBSTEPS, repeats: int = 7) -> dict:
    """realtime_factor: simulated seconds per wall second of the firmware engine (one core,
    one axis moving: ulnar-30 held for `simulated_s`, ideal camera, 1 kHz). Best of `repeats`
    (a run of 60 s takes about 6 ms: the best of several is the machine's figure when other
    processes share its cores)."""
    from .config import load_config

    cfg = cfg or load_config()
    traj = get_trajectory("ulnar-30", cfg, duration_s=simulated_s)
    cam = CAMERAS["ideal"]
    best = math.inf
    for _ in range(max(1, repeats)):
        prep = _prepare(cfg, traj, controller, None, None, cam, substeps, None, axes=1, record=("theta", "u"))
        t0 = time.perf_counter()
        _run(prep)
        best = min(best, time.perf_counter() - t0)
    sim_s = prep.n * fwtables.DT_S
    return {
        "bench": "sil",
        "realtime_factor": sim_s / best,
        "simulated_s": sim_s,
        "wall_s": best,
        "ticks": prep.n,
        "tick_ns": best / prep.n * 1e9,
        "control_hz": 1.0 / fwtables.DT_S,
        "substeps": substeps,
        "controller": controller,
        "axes": 1,
        "camera": "ideal",
    }
