"""The firmware's tables and parameters, generated from a wrist config by the double model.

One truth: this module is the only place that turns a `WristConfig` into the firmware's
fixed-point numbers. It writes `firmware/core/tables_gen.h` (committed for the default
config, checked against the config by a test and carrying its hash) and it hands the same
numbers to the native library at run time (`FirmwareData.params_array()`), so a SIL run of any
config uses exactly what the generator would have flashed.

Formats (see firmware/core/fixed.h): state Q3_28 / Q7_24 / Q11_20 / Q15_16 in int32, and
coefficients K<F>: int16 mantissa with F fractional bits, fixed per role (the table PARAMS).
A value that does not fit its role's format is refused with a ConfigError naming it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import ConfigError, WristConfig
from ..model import Beam
from ..model.kinematics import TENDONS, tendon_length_change
from ..sim.plant import TENDON_ORDER

DT_S = 1e-3  # the control tick (1 kHz), fixed in the firmware
# firmware controller ids (wrist::ControllerKind)
CONTROLLER_IDS = {"smc-paper": 0, "smc-sgn": 1, "smc": 2, "pid": 3}

# ---- tables: sizes and grids (powers of two, so indexing is a shift on the AVR) ------------
TANH_SHIFT = 5  # tanh table step 2^-5 on |x| in [0, 8]
TANH_N = 8 * (1 << TANH_SHIFT) + 1  # 257 entries, uint16 Q0.16 of tanh(|x|)
DL_SHIFT = 4  # tendon-length grid step 2^-4 rad in both axes
DL_FRAC_BITS = 21  # dl table entries: int16, metres * 2^21 (LSB 0.48 um)
TMB_SHIFT = 5  # TMB table step 2^-5 N of desired force
TMB_MAX_HALF = 64

# Observer gains per camera (per-sample corrections theta += L1 nu, omega += L2 nu,
# bias += L3 nu, nu the innovation at the capture time; the bias is a force the model misses).
# Tuned in SIL (tests/test_sil_acceptance.py, test_estimator_*: convergence).
OBSERVER_GAINS = {
    "ideal": {"l1": 1.0, "l2": 100.0, "l3": 0.0},  # every tick, no latency: take the angle, trim the rate
    "realistic": {"l1": 0.35, "l2": 3.0, "l3": 0.5},  # 60 Hz, 30 ms latency, 0.1 deg noise (the default)
}


def observer_gains(rate_hz: float) -> dict[str, float]:
    """Observer gains for a camera rate: ideal set at >= 500 Hz, realistic set at <= 120 Hz."""
    if rate_hz >= 500.0:
        return dict(OBSERVER_GAINS["ideal"])
    return dict(OBSERVER_GAINS["realistic"])


# ---- parameters: (name, kind, frac bits, doc). kind: "k" int16 coefficient, "q" int32 Fx, "i" int32
PARAMS: list[tuple[str, str, int, str]] = [
    # estimator: omega += dt/m (u + b - M), M = s_k theta + s_c omega (the smc law's model term of the
    # same estimate, firmware/core/estimator.h); theta += dt (omega_old + omega_new)/2
    ("est_dt_m", "k", 19, "dt / m (rad/s per N)"),
    # (two unused slots, 0, where c dt/m and k dt/m were: the offsets after them, which the
    # firmware's assembly reads, stay as they are)
    ("spare_2", "k", 0, "unused (0)"),
    ("spare_4", "k", 0, "unused (0)"),
    ("est_dt", "k", 24, "dt (s)"),
    ("est_l1", "k", 14, "observer angle gain per sample"),
    ("est_l2", "k", 8, "observer rate gain per sample (1/s)"),
    ("est_l3", "k", 10, "observer force-bias gain per sample (N/rad)"),
    # limits
    ("force_max", "q", 24, "control force clip (N)"),
    ("angle_max", "q", 28, "angle range (rad)"),
    # paper SMC: sigma = P1 e + P2 omega; U = -(a omega + b s(sigma)), a = m P1/P2, b = m P3/P2
    ("sp_p1", "k", 6, "P1"),
    ("sp_p2", "k", 10, "P2"),
    ("sp_a", "k", 11, "m P1 / P2 (N s/rad)"),
    ("sp_b", "k", 11, "m P3 / P2 (N)"),
    # smc (default): sigma = e' + lam e + w, w = ki z = int ki e dt;
    # U = k theta + c omega + m acc_ref - m lam e' - m ki e - m eta tanh(sigma / phi)
    ("s_lam", "k", 8, "lambda (1/s)"),
    ("s_ki", "k", 4, "ki (1/s^2)"),
    ("s_inv_phi", "k", 11, "1 / phi (s/rad)"),
    ("s_k", "k", 12, "model stiffness k (N/rad)"),
    ("s_c", "k", 12, "model damping c (N s/rad)"),
    ("s_m", "k", 18, "model inertia m"),
    ("s_mlam", "k", 11, "m lambda"),
    ("s_mki", "k", 9, "m ki"),
    ("s_meta", "k", 11, "m eta (N)"),
    ("s_w_max", "q", 20, "clamp of w = ki z, the integral's term (rad/s): m w_max = force_max"),
    ("s_kidt", "k", 14, "ki dt (1/s): w's step per unit of error"),
    # PID: u = kp e + ki I + kd d, d filtered derivative of -theta
    ("pid_kp", "k", 8, "kp (N/rad)"),
    ("pid_ki", "k", 8, "ki (N/(rad s))"),
    ("pid_kd", "k", 10, "kd (N s/rad)"),
    ("pid_alpha", "k", 15, "dt / (tf + dt)"),
    ("pid_inv_dt", "k", 4, "1 / dt (1/s)"),
    # actuation
    ("act_half_cos", "k", 16, "|cos alpha| / sum(cos^2 alpha) of the tendon azimuths (0.3536)"),
    ("act_pre", "q", 24, "pretension (N)"),
    ("act_tmin", "q", 24, "minimum tension (N)"),
    ("act_tmax", "q", 24, "maximum tension (N)"),
    ("act_steps_per_n", "k", 7, "microsteps per N of tension change (steps_per_m / k_t)"),
    ("act_steps_per_m", "k", -3, "microsteps per metre of tendon"),
    ("act_cos_per_step", "k", 21, "|cos alpha| k_t / steps_per_m: axis force of a microstep of spool (N)"),
    ("act_vmax", "q", 16, "spool speed limit (microsteps per tick)"),
    ("act_amax", "q", 16, "spool acceleration limit (microsteps per tick^2)"),
    # tables
    ("dl_half", "i", 0, "tendon-length grid half width in cells of 2^-4 rad"),
    ("tmb_half", "i", 0, "TMB table half width in cells of 2^-5 N"),
]
PARAM_NAMES = [p[0] for p in PARAMS]


# Where each firmware parameter comes from in the config (for the message when one does not fit).
_M = "[dynamics] effective_inertia_kg"
_ACT = "[actuation] microsteps, spool_radius_m, steps_per_rev"
_SOURCES = {
    "est_dt_m": _M,
    "est_l1": "the camera rate (the observer's gains)", "est_l2": "the camera rate (the observer's gains)",
    "est_l3": "the camera rate (the observer's gains)",
    "force_max": "[limits] force_max_n", "angle_max": "[limits] angle_max_deg",
    "sp_p1": "[controller.smc-paper] p1", "sp_p2": "[controller.smc-paper] p2",
    "sp_a": f"[controller.smc-paper] p1 / p2 times {_M}", "sp_b": f"[controller.smc-paper] p3 / p2 times {_M}",
    "s_lam": "[controller.smc] lam", "s_ki": "[controller.smc] ki", "s_inv_phi": "[controller.smc] phi",
    "s_k": "[dynamics] stiffness_n_per_rad", "s_c": "[dynamics] damping_n_s_per_rad", "s_m": _M,
    "s_mlam": f"[controller.smc] lam times {_M}", "s_mki": f"[controller.smc] ki times {_M}",
    "s_meta": f"[controller.smc] eta times {_M}", "s_w_max": f"[limits] force_max_n / {_M}",
    "s_kidt": "[controller.smc] ki",
    "pid_kp": "[controller.pid] kp", "pid_ki": "[controller.pid] ki", "pid_kd": "[controller.pid] kd",
    "pid_alpha": "[controller.pid] derivative_filter_s",
    "act_pre": "[actuation] pretension_n", "act_tmin": "[actuation] min_tension_n", "act_tmax": "[limits] tension_max_n",
    "act_steps_per_n": f"{_ACT} / [actuation] tendon_stiffness_n_per_m", "act_steps_per_m": _ACT,
    "act_cos_per_step": f"[actuation] tendon_stiffness_n_per_m / ({_ACT})",
    "act_vmax": f"[limits] tendon_speed_max_m_s times {_ACT}", "act_amax": f"[limits] tendon_accel_max_m_s2 times {_ACT}",
}

# The parameters that scale with microsteps per metre of tendon (the actuation's), and the
# DM542's microstep settings (its SW5-SW8 table: 400 .. 25600 pulses a revolution of 200 steps).
_PER_STEP = ("act_steps_per_n", "act_steps_per_m", "act_cos_per_step", "act_vmax", "act_amax")
DM542_MICROSTEPS = (2, 4, 5, 8, 10, 16, 20, 25, 32, 40, 50, 64, 100, 125, 128)


def _per_step_fits(v: dict[str, float], spm: float) -> bool:
    """Whether the per-step parameters fit their formats at spm microsteps per metre."""
    scaled = {name: v[name] * (spm / v["act_steps_per_m"]) ** (-1 if name == "act_cos_per_step" else 1)
              for name in _PER_STEP}
    try:
        for name, kind, frac, _doc in PARAMS:
            if name in scaled:
                _fit(name, kind, frac, scaled[name])
    except ConfigError:
        return False
    return True


def _fit(name: str, kind: str, frac: int, value: float) -> int:
    raw = int(math.floor(value * 2.0**frac + 0.5))
    lim = (1 << 15) if kind == "k" else (1 << 31)
    if not (-lim <= raw < lim):
        fmt = f"K<{frac}>" if kind == "k" else f"Q{31 - frac}.{frac}"
        hi = (lim - 1) / 2.0**frac
        raise ConfigError(f"firmware parameter {name} = {value:g} does not fit its format {fmt} (max {hi:g})")
    if kind == "k" and value != 0.0 and abs(raw) < 256:
        raise ConfigError(
            f"firmware parameter {name} = {value:g} would keep fewer than 8 significant bits in K<{frac}>"
        )
    return raw


def to_raw(value: float, frac: int) -> int:
    """Round to nearest, ties up: the same rounding as the firmware."""
    return int(math.floor(value * 2.0**frac + 0.5))


@dataclass
class FirmwareData:
    """Everything the generator derives from one config (values in double and in raw fixed point)."""

    cfg_name: str
    cfg_hash: str
    values: dict[str, float]
    raw: dict[str, int]
    tanh: np.ndarray  # uint16 (TANH_N,)
    dl: np.ndarray  # int16 (N, N): tendon 5's length change, [i_u, i_f]
    tmb: np.ndarray  # int32 Q3_28 (2 tmb_half + 1,)

    def params_array(self) -> np.ndarray:
        return np.array([self.raw[n] for n in PARAM_NAMES], dtype=np.int32)


def _gains(cfg: WristConfig, name: str, gains: dict[str, float] | None) -> dict[str, float]:
    return cfg.gains_for(name, gains)


def _check_device_ranges(cfg: WristConfig, gains: dict[str, dict[str, float]]) -> None:
    """Every config value the device also holds as a protocol parameter must be within that
    parameter's range (protocol/messages.toml [[param]]): the firmware clamps a default beyond it
    at boot, so the device would run with another value than the config (and the SIL) says."""
    from ..link import params as P

    for p in P.PARAMS.values():
        if p.config is None:
            continue
        section, _, key = p.config.rpartition(".")
        if section.startswith("controller."):
            ctrl = section.split(".", 1)[1]
            value = cfg.gains_for(ctrl, gains.get(ctrl))[key]
        else:
            value = cfg.raw[section][key]
        si = math.radians(value) if p.config_unit == "deg" else value
        if p.min <= si <= p.max:
            continue
        if p.config_unit == "deg":
            rng = f"{math.degrees(p.min):.4g} .. {math.degrees(p.max):.4g} deg"
        else:
            rng = f"{p.min:g} .. {p.max:g} {p.unit}"
        nearest = p.max if si > p.max else p.min
        raise ConfigError(
            f"{cfg.source}: [{section}] {key} = {value:g} is beyond the firmware's parameter {p.name}, which holds "
            f"{rng} (protocol/messages.toml): the device would clamp it to {nearest:g} {p.unit} and run with that; "
            "give a value within that range")


def _sum_cos2() -> float:
    """sum(cos^2 alpha) of the tendon azimuths: half_cos times it is |cos alpha|."""
    return float(sum(math.cos(TENDONS[t]) ** 2 for t in TENDON_ORDER))


def _half_cos() -> float:
    """The tendon distribution weight. The firmware uses the symmetry of TENDONS (four holes
    at 45 + 90 j deg: 5 at 45, 2 at 135, 1 at 225, 4 at 315): checked here, not assumed."""
    expect = {5: 45.0, 2: 135.0, 1: 225.0, 4: 315.0}
    for t, deg in expect.items():
        if abs(math.degrees(TENDONS[t]) % 360.0 - deg) > 1e-9:
            raise ConfigError(f"firmware actuation assumes tendon {t} at {deg} deg")
    c = np.array([math.cos(TENDONS[t]) for t in TENDON_ORDER])
    return float(abs(c[0]) / np.sum(c * c))


def tanh_table() -> np.ndarray:
    x = np.arange(TANH_N) / float(1 << TANH_SHIFT)
    return np.minimum(np.floor(np.tanh(x) * 65536.0 + 0.5), 65535).astype(np.uint16)


def dl_grid_half(cfg: WristConfig) -> int:
    return int(math.ceil(cfg.limits.angle_max_rad * (1 << DL_SHIFT) - 1e-9))


def dl_table(cfg: WristConfig) -> np.ndarray:
    """Tendon 5's path-length change on the grid; the other tendons are its mirror images."""
    g = cfg.geometry
    half = dl_grid_half(cfg)
    ax = np.arange(-half, half + 1) / float(1 << DL_SHIFT)
    tu, tf = np.meshgrid(ax, ax, indexing="ij")
    dl = tendon_length_change(tu, tf, 5, g.tendon_radius_m, g.section_length_m, g.disc_count)
    raw = np.floor(dl * 2.0**DL_FRAC_BITS + 0.5)
    if np.max(np.abs(raw)) >= 32767:
        worst = np.max(np.abs(raw), axis=None)
        # the widest grid (from the centre out) whose entries still fit: the angle range that does
        ring = np.maximum(np.abs(np.arange(-half, half + 1))[:, None], np.abs(np.arange(-half, half + 1))[None, :])
        fits = [h for h in range(half + 1) if np.max(np.abs(raw[ring <= h])) < 32767]
        most = math.degrees(fits[-1] / float(1 << DL_SHIFT)) if fits and fits[-1] > 0 else 0.0
        raise ConfigError(
            f"{cfg.source}: the tendons' path-length change over [limits] angle_max_deg = {cfg.limits.angle_max_deg:g} "
            f"(both axes) reaches {worst / 2.0**DL_FRAC_BITS * 1e3:.1f} mm with [geometry] tendon_radius_m = "
            f"{g.tendon_radius_m:g}; the firmware's tendon table holds {32766 / 2.0**DL_FRAC_BITS * 1e3:.1f} mm (int16, 2^-21 m): "
            f"give angle_max_deg at most {math.floor(most)} (with this tendon radius) or a smaller tendon_radius_m")
    return raw.astype(np.int16)


def tmb_half(cfg: WristConfig) -> int:
    beam = Beam.from_config(cfg)
    f_max = float(beam.tmb_force(cfg.limits.angle_max_rad))
    half = int(math.ceil(f_max * (1 << TMB_SHIFT) - 1e-9))
    if half > TMB_MAX_HALF:
        f_table = TMB_MAX_HALF / float(1 << TMB_SHIFT)
        most = math.degrees(float(beam.tmb_angle(f_table)))
        raise ConfigError(
            f"{cfg.source}: the Timoshenko beam of [geometry] and [material] needs a tip force of {f_max:.3g} N to bend "
            f"to [limits] angle_max_deg = {cfg.limits.angle_max_deg:g}; the firmware's TMB table holds +-{f_table:g} N "
            f"({TMB_MAX_HALF} cells of 2^-{TMB_SHIFT} N): give angle_max_deg at most {math.floor(most)}, or a softer beam "
            "(a smaller backbone_diameter_m or youngs_modulus_pa, a longer section_length_m)")
    return max(half, 1)


def tmb_table(cfg: WristConfig) -> np.ndarray:
    beam = Beam.from_config(cfg)
    half = tmb_half(cfg)
    f = np.arange(-half, half + 1) / float(1 << TMB_SHIFT)
    theta = beam.tmb_angle(f)  # exact at every node: the last cell reaches just past the range
    return np.floor(theta * 2.0**28 + 0.5).astype(np.int32)


def derive(
    cfg: WristConfig,
    controller: str = "smc",
    gains: dict[str, float] | None = None,
    camera_rate_hz: float = 60.0,
    observer: dict[str, float] | None = None,
) -> FirmwareData:
    """All firmware numbers for a config; `gains` overrides the gains of `controller`.

    The paper's two laws share one parameter set: smc-sgn's gains when `controller` is
    smc-sgn, smc-paper's otherwise.
    """
    if controller not in CONTROLLER_IDS:
        raise ValueError(f"unknown firmware controller {controller!r}; known: {', '.join(CONTROLLER_IDS)}")
    gains = {controller: dict(gains)} if gains else {}
    d, a, lim = cfg.dynamics, cfg.actuation, cfg.limits
    m, c, k = d.effective_inertia_kg, d.damping_n_s_per_rad, d.stiffness_n_per_rad
    obs = dict(observer_gains(camera_rate_hz))
    if observer:
        obs.update(observer)
    paper = "smc-sgn" if controller == "smc-sgn" else "smc-paper"
    sp = _gains(cfg, paper, gains.get(paper))
    s = _gains(cfg, "smc", gains.get("smc"))
    pid = _gains(cfg, "pid", gains.get("pid"))
    _check_device_ranges(cfg, gains)
    spm = a.steps_per_m
    v: dict[str, float] = {
        "est_dt_m": DT_S / m,
        "spare_2": 0.0,
        "spare_4": 0.0,
        "est_dt": DT_S,
        "est_l1": obs["l1"],
        "est_l2": obs["l2"],
        "est_l3": obs["l3"],
        "force_max": lim.force_max_n,
        "angle_max": lim.angle_max_rad,
        "sp_p1": sp["p1"],
        "sp_p2": sp["p2"],
        "sp_a": m * sp["p1"] / sp["p2"],
        "sp_b": m * sp["p3"] / sp["p2"],
        "s_lam": s["lam"],
        "s_ki": s["ki"],
        "s_inv_phi": 1.0 / s["phi"],
        "s_k": k,
        "s_c": c,
        "s_m": m,
        "s_mlam": m * s["lam"],
        "s_mki": m * s["ki"],
        "s_meta": m * s["eta"],
        # (ki times the former clamp of z, min(7.9 rad s, force_max / (m ki)); within Q20's range)
        "s_w_max": min(7.9 * s["ki"], lim.force_max_n / m, 2047.0) if s["ki"] > 0 else 0.0,
        "s_kidt": s["ki"] * DT_S,
        "pid_kp": pid["kp"],
        "pid_ki": pid["ki"],
        "pid_kd": pid["kd"],
        "pid_alpha": DT_S / (pid["derivative_filter_s"] + DT_S),
        "pid_inv_dt": 1.0 / DT_S,
        "act_half_cos": _half_cos(),
        "act_pre": a.pretension_n,
        "act_tmin": a.min_tension_n,
        "act_tmax": lim.tension_max_n,
        "act_steps_per_n": spm / a.tendon_stiffness_n_per_m,
        "act_steps_per_m": spm,
        "act_cos_per_step": _half_cos() * _sum_cos2() * a.tendon_stiffness_n_per_m / spm,
        "act_vmax": lim.tendon_speed_max_m_s * spm * DT_S,
        "act_amax": lim.tendon_accel_max_m_s2 * spm * DT_S * DT_S,
        "dl_half": float(dl_grid_half(cfg)),
        "tmb_half": float(tmb_half(cfg)),
    }
    # the actuation takes T - T_pre in Q10 (+-32 N): the tension span must fit it
    span = max(v["act_tmax"] - v["act_pre"], v["act_pre"] - v["act_tmin"])
    if span >= 32.0:
        raise ConfigError(f"tensions from {v['act_tmin']:g} to {v['act_tmax']:g} N around the pretension {v['act_pre']:g} N: "
                          "the firmware's actuation needs them within 32 N of the pretension")
    raw = {}
    for name, kind, frac, _doc in PARAMS:
        if kind == "i":
            raw[name] = int(v[name])
            continue
        try:
            raw[name] = _fit(name, kind, frac, v[name])
        except ConfigError as exc:
            where = f"{exc}: it comes from {_SOURCES.get(name, 'the config')}"
            if name in _PER_STEP:
                fits = [n for n in DM542_MICROSTEPS if _per_step_fits(v, spm * n / a.microsteps)]
                where += (f" (microsteps = {a.microsteps} now; with the other values as they are the firmware "
                          f"holds the DM542 settings {', '.join(map(str, fits)) or 'none'})")
            raise ConfigError(where) from None
    return FirmwareData(
        cfg_name=cfg.name,
        cfg_hash=cfg.hash,
        values=v,
        raw=raw,
        tanh=tanh_table(),
        dl=dl_table(cfg),
        tmb=tmb_table(cfg),
    )


def _c_array(values, per_line: int = 12) -> str:
    vals = [str(int(x)) for x in np.asarray(values).ravel()]
    lines = [", ".join(vals[i : i + per_line]) for i in range(0, len(vals), per_line)]
    return "    " + ",\n    ".join(lines)


def render_header(cfg: WristConfig) -> str:
    fw = derive(cfg)
    out = [
        "// GENERATED by wristctl.firmware.tables from the wrist config: do not edit.",
        f"// config: {fw.cfg_name} ({Path(cfg.source).name}), hash {fw.cfg_hash}",
        "// regenerate: wristctl firmware tables --config CONFIG --out firmware/core/tables_gen.h",
        "#pragma once",
        "#include <stdint.h>",
        '#include "fixed.h"',
        '#include "progmem.h"',
        "",
        "namespace wrist {",
        "namespace gen {",
        "",
        f'constexpr char kConfigName[] = "{fw.cfg_name}";',
        f'constexpr char kConfigHash[] = "{fw.cfg_hash}";',
        f"constexpr uint32_t kConfigHash32 = 0x{fw.cfg_hash[:8]}UL;",
        f"constexpr int kTanhShift = {TANH_SHIFT};",
        f"constexpr int kTanhN = {TANH_N};",
        f"constexpr int kDlShift = {DL_SHIFT};",
        f"constexpr int kDlFracBits = {DL_FRAC_BITS};",
        f"constexpr int kTmbShift = {TMB_SHIFT};",
        f"constexpr int kDlHalf = {fw.raw['dl_half']};",
        f"constexpr int kDlN = {2 * fw.raw['dl_half'] + 1};",
        f"constexpr int kTmbHalf = {fw.raw['tmb_half']};",
        f"constexpr int kTmbN = {2 * fw.raw['tmb_half'] + 1};",
        f"constexpr int kParamCount = {len(PARAMS)};",
        "",
        "// The parameter block, in the order of wristctl.firmware.tables.PARAMS.",
        "struct Params {",
    ]
    for name, kind, frac, doc in PARAMS:
        typ = {"k": f"K<{frac}>", "q": f"Fx<{frac}>", "i": "int32_t"}[kind]
        out.append(f"    {typ} {name};  // {doc}")
    out += ["};", "", "constexpr Params kDefaultParams = {"]
    for name, kind, frac, _doc in PARAMS:
        r = fw.raw[name]
        if kind == "i":
            out.append(f"    {r},  // {name}")
        elif kind == "k":
            out.append(f"    {{static_cast<int16_t>({r})}},  // {name} = {fw.values[name]:.9g}")
        else:
            out.append(f"    {{static_cast<int32_t>({r}L)}},  // {name} = {fw.values[name]:.9g}")
    out += ["};", "", "// Fill a Params from raw values in PARAMS order (the native library's entry).",
            "inline void params_from_array(Params& p, const int32_t* v) {"]
    for i, (name, kind, _frac, _doc) in enumerate(PARAMS):
        if kind == "k":
            out.append(f"    p.{name}.raw = static_cast<int16_t>(v[{i}]);")
        elif kind == "q":
            out.append(f"    p.{name}.raw = v[{i}];")
        else:
            out.append(f"    p.{name} = v[{i}];")
    out += ["}", "", "inline void params_to_array(const Params& p, int32_t* v) {"]
    for i, (name, kind, _frac, _doc) in enumerate(PARAMS):
        out.append(f"    v[{i}] = p.{name}" + (".raw;" if kind in "kq" else ";"))
    out += [
        "}",
        "",
        "// tanh(|x|) for |x| = i 2^-5, uint16 Q0.16 (65535 stands for 1).",
        f"const uint16_t kTanhTable[kTanhN] WRIST_PROGMEM = {{\n{_c_array(fw.tanh)}\n}};",
        "",
        "// Tendon 5's path-length change (m * 2^21) at (theta_u, theta_f) = ((i - kDlHalf), (j - kDlHalf)) 2^-4 rad,",
        "// row-major [i][j]; tendons 4, 2, 1 are its mirror images in theta_f, theta_u, both.",
        f"const int16_t kDlTable[kDlN * kDlN] WRIST_PROGMEM = {{\n{_c_array(fw.dl)}\n}};",
        "",
        "// TMB: desired force (i - kTmbHalf) 2^-5 N -> theta_b (Q3_28 rad); forces beyond the table clip to its ends.",
        f"const int32_t kTmbTable[kTmbN] WRIST_PROGMEM = {{\n{_c_array(fw.tmb, 6)}\n}};",
        "",
        "}  // namespace gen",
        "}  // namespace wrist",
        "",
    ]
    return "\n".join(out)


def repo_header_path() -> Path:
    """firmware/core/tables_gen.h of the source tree this package lives in."""
    return Path(__file__).resolve().parents[3] / "firmware" / "core" / "tables_gen.h"
