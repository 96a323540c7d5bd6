"""The wrist configuration: one TOML format, validated, hashed.

Every other part of the product (model, plant, controllers, firmware tables) reads its
numbers from a `WristConfig`; nothing else holds a copy of them.
"""
from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

DEFAULT_CONFIG_NAME = "prisma-wrist"


class GainsError(ValueError):
    """Gain overrides (--gains) that the controller does not have or whose values are out of range:
    a usage error of the command that was given them."""


class ConfigError(ValueError):
    """A config file is missing, unreadable or has a value out of its allowed range."""


@dataclass(frozen=True)
class Spec:
    """One key: its type, its allowed closed range, and what the key is (the why of its range,
    quoted by the error message)."""

    kind: type
    lo: float | None = None
    hi: float | None = None
    required: bool = True
    default: Any = None
    why: str = ""


_POS = 1e-12  # "strictly positive" lower bound for physical quantities

# section -> key -> Spec. This table is the schema; the error messages quote it.
SCHEMA: dict[str, dict[str, Spec]] = {
    "wrist": {"name": Spec(str, why="the wrist's name, recorded with every run")},
    "geometry": {
        "section_length_m": Spec(float, 0.005, 1.0, why="the bending section's length, in metres"),
        "disc_count": Spec(int, 1, 50, why="the discs the tendons pass through, at least one"),
        "disc_pitch_m": Spec(float, 0.0005, 0.5, why="the distance between discs, in metres: section_length_m / disc_count"),
        "tendon_radius_m": Spec(float, 0.0005, 0.1,
                                why="the tendon holes' distance from the central axis, in metres: a positive lever arm"),
        "backbone_diameter_m": Spec(float, 0.0005, 0.2, why="the equivalent solid backbone's diameter, in metres"),
    },
    "material": {
        "youngs_modulus_pa": Spec(float, 1e3, 1e12, why="the backbone's Young's modulus E in Pa (silicone about 1e6, steel 2e11)"),
        "shear_modulus_pa": Spec(float, 1e2, 1e12, why="the backbone's shear modulus G in Pa, E / (2 (1 + nu)) if isotropic"),
        "shear_coefficient": Spec(float, 0.1, 1.0, why="Timoshenko's shear coefficient, at most 1 (0.886 for a solid circle)"),
        "density_kg_m3": Spec(float, 1.0, 30000.0, why="the backbone's density in kg/m^3 (recorded only: the dynamics take [dynamics] effective_inertia_kg)"),
    },
    "dynamics": {
        "effective_inertia_kg": Spec(float, 1e-6, 100.0,
                                     why="m of m theta'' + c theta' + k theta = u: positive, the dynamics divide by it"),
        "stiffness_n_per_rad": Spec(float, 0.0, 1e4,
                                    why="k of m theta'' + c theta' + k theta = u, in N/rad: negative springs would push the wrist away from straight"),
        "damping_n_s_per_rad": Spec(float, 0.0, 1e4, why="c of m theta'' + c theta' + k theta = u, in N s/rad: negative damping would feed energy in"),
        "coulomb_friction_n": Spec(float, 0.0, 100.0, required=False, default=0.0, why="dry friction in N, not negative"),
        "friction_smoothing_rad_s": Spec(float, 1e-6, 10.0, required=False, default=0.01,
                                         why="the speed below which the friction is smoothed, in rad/s: positive"),
    },
    "actuation": {
        "spool_radius_m": Spec(float, 0.0005, 0.1, why="the spool's radius on the motor shaft, in metres"),
        "steps_per_rev": Spec(int, 1, 100000, why="the motor's full steps per turn (200 for a 1.8 deg motor)"),
        "microsteps": Spec(int, 1, 512, why="the driver's microsteps per full step (the DM542's switch setting)"),
        "tendon_stiffness_n_per_m": Spec(float, 1.0, 1e8, why="the tendon's series stiffness between spool and disc, in N/m"),
        "pretension_n": Spec(float, 0.0, 1000.0, why="the tension every tendon is held at at rest, in N"),
        "min_tension_n": Spec(float, 0.0, 1000.0, why="the tension below which a tendon counts as slack, in N"),
    },
    "limits": {
        "angle_max_deg": Spec(float, 1.0, 89.0,
                              why="disc 5's range of motion in degrees, not radians (50 deg = 0.873 rad); "
                                  "the constant-curvature model holds below 90 deg"),
        "force_max_n": Spec(float, _POS, 1e4, why="the control force's clip, in N: positive"),
        "tension_max_n": Spec(float, _POS, 1e4, why="a tendon's tension limit, in N: positive"),
        "tendon_speed_max_m_s": Spec(float, _POS, 100.0, why="the spools' speed limit, in m/s of tendon: positive"),
        "tendon_accel_max_m_s2": Spec(float, _POS, 1e5, why="the spools' acceleration limit, in m/s^2 of tendon: positive"),
    },
}

# The DM542's microstep settings (its switches SW5-SW8: 400 to 25,600 pulses a turn of a 1.8 deg motor).
DM542_MICROSTEPS = frozenset({2, 4, 5, 8, 10, 16, 20, 25, 32, 40, 50, 64, 100, 125, 128})

# The most microsteps per metre of tendon the AVR image keeps up with at the start of a fast move (its
# four motors and the controller at once: about 60,000 steps/s, `wristctl bench avr`'s
# step_rate_max_controller_running). Measured on --port pil, ulnar-30 and flexion-30 with the shipped
# gains: 132,629 (25 microsteps, 6 mm spool) runs at any tendon speed limit; 169,765 (32) latches
# tick_overrun (4 x 15,500 steps/s at the move's start), also at a 0.125 m/s limit.
STEPS_PER_M_MEGA = 135_000

# Controllers that do not fit the MCU: no firmware parameters, reference engine only.
HOST_ONLY_CONTROLLERS = ("mpc",)

# Controllers: gains per controller name. Unknown controller sections are refused.
GAIN_SCHEMA: dict[str, dict[str, Spec]] = {
    "smc-paper": {"p1": Spec(float, 0.0, 1e5, why="P1 of sigma = P1 e + P2 theta', not negative"),
                  "p2": Spec(float, 1e-6, 1e5, why="P2 of sigma = P1 e + P2 theta': positive, the law divides by it"),
                  "p3": Spec(float, 0.0, 1e5, why="P3, the switching gain, not negative")},
    "smc-sgn": {"p1": Spec(float, 0.0, 1e5, why="P1 of sigma = P1 e + P2 theta', not negative"),
                "p2": Spec(float, 1e-6, 1e5, why="P2 of sigma = P1 e + P2 theta': positive, the law divides by it"),
                "p3": Spec(float, 0.0, 1e5, why="P3, the switching gain, not negative")},
    # this project's default SMC (firmware/core/control.h): sigma = e' + lam e + ki int(e),
    # U = k theta + c theta' + m theta_r'' - m lam e' - m ki e - m eta tanh(sigma / phi).
    # Ranges: what the firmware's fixed-point formats hold (wristctl.firmware.tables.PARAMS).
    "smc": {
        "lam": Spec(float, 0.0, 127.0, required=False, default=30.0, why="in 1/s; the firmware's format holds up to 127"),
        "ki": Spec(float, 0.0, 2047.0, required=False, default=225.0, why="in 1/s^2; the firmware's format holds up to 2047"),
        "eta": Spec(float, 0.0, 300.0, required=False, default=40.0, why="in rad/s^2; the firmware's format holds up to 300"),
        "phi": Spec(float, 0.07, 1e3, required=False, default=1.0,
                    why="the boundary layer in rad/s: positive, and the firmware holds 1 / phi up to 14.3"),
    },
    "pid": {
        "kp": Spec(float, 0.0, 1e5, why="in N/rad, not negative"),
        "ki": Spec(float, 0.0, 1e5, why="in N/(rad s), not negative"),
        "kd": Spec(float, 0.0, 1e5, why="in N s/rad, not negative"),
        "derivative_filter_s": Spec(float, 1e-5, 1.0, required=False, default=0.005,
                                    why="the derivative filter's time constant in s: positive"),
    },
    # host-only MPC (wristctl.control.mpc): weights of its QP; defaults tuned on ulnar-30
    "mpc": {
        "q": Spec(float, 0.0, 1e9, required=False, default=1.0e4),
        "q_v": Spec(float, 0.0, 1e9, required=False, default=10.0),
        "rho": Spec(float, 1e-9, 1e9, required=False, default=1.0),
        "horizon": Spec(float, 2, 400, required=False, default=40),
        "period_s": Spec(float, 1e-3, 0.1, required=False, default=0.01),
    },
}


@dataclass(frozen=True)
class Geometry:
    section_length_m: float
    disc_count: int
    disc_pitch_m: float
    tendon_radius_m: float
    backbone_diameter_m: float

    @property
    def area_m2(self) -> float:
        return math.pi * self.backbone_diameter_m**2 / 4.0

    @property
    def second_moment_m4(self) -> float:
        return math.pi * self.backbone_diameter_m**4 / 64.0


@dataclass(frozen=True)
class Material:
    youngs_modulus_pa: float
    shear_modulus_pa: float
    shear_coefficient: float
    density_kg_m3: float


@dataclass(frozen=True)
class Dynamics:
    effective_inertia_kg: float
    stiffness_n_per_rad: float
    damping_n_s_per_rad: float
    coulomb_friction_n: float = 0.0
    friction_smoothing_rad_s: float = 0.01


@dataclass(frozen=True)
class Actuation:
    spool_radius_m: float
    steps_per_rev: int
    microsteps: int
    tendon_stiffness_n_per_m: float
    pretension_n: float
    min_tension_n: float

    @property
    def steps_per_m(self) -> float:
        """Motor microsteps per metre of tendon wound onto the spool."""
        return self.steps_per_rev * self.microsteps / (2.0 * math.pi * self.spool_radius_m)


@dataclass(frozen=True)
class Limits:
    angle_max_deg: float
    force_max_n: float
    tension_max_n: float
    tendon_speed_max_m_s: float
    tendon_accel_max_m_s2: float

    @property
    def angle_max_rad(self) -> float:
        return math.radians(self.angle_max_deg)


@dataclass(frozen=True)
class WristConfig:
    name: str
    geometry: Geometry
    material: Material
    dynamics: Dynamics
    actuation: Actuation
    limits: Limits
    gains: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    source: str = "<memory>"
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)
    # values the loader takes that are likely a mistake on a real wrist (the commands print them)
    warnings: tuple[str, ...] = field(default=(), repr=False, compare=False)

    @property
    def hash(self) -> str:
        """First 16 hex digits of SHA-256 over the canonical JSON of the validated values.

        Comments and key order in the file do not change it; any value does. The firmware
        reports the hash its tables were generated from, and the host compares.
        """
        return config_hash(self.raw)

    @property
    def hash32(self) -> int:
        return int(self.hash[:8], 16)

    @property
    def label(self) -> str:
        """The name, and the file when it is not the built-in one of that name (a copied config
        keeps the name it was copied from)."""
        try:
            builtin = Path(self.source) == builtin_config_path(self.name)
        except (TypeError, ValueError):
            builtin = False
        return self.name if builtin or self.source == "<memory>" else f"{self.name} ({self.source})"

    @property
    def heading(self) -> str:
        """What a command's first line says of the config: its label and the start of its hash."""
        return f"config {self.label}, hash {self.hash[:8]}"

    def gains_for(self, controller: str, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """The controller's gains: schema defaults, then the config's, then `overrides` (which
        may only name gains the controller has)."""
        if controller not in GAIN_SCHEMA:
            raise ConfigError(f"unknown controller {controller!r}; known: {', '.join(GAIN_SCHEMA)}")
        out = {k: s.default for k, s in GAIN_SCHEMA[controller].items()}
        out.update(self.gains.get(controller, {}))
        missing = [k for k, v in out.items() if v is None]
        if missing:
            raise ConfigError(f"{self.source}: [controller.{controller}] lacks {', '.join(missing)}")
        if overrides:
            unknown = sorted(set(overrides) - set(out))
            if unknown:
                raise GainsError(f"controller {controller} has no gain(s) {', '.join(unknown)}; it takes {', '.join(out)}")
            for k, v in overrides.items():  # (the same ranges as the config file's)
                spec = GAIN_SCHEMA[controller][k]
                if not (isinstance(v, (int, float)) and math.isfinite(v) and spec.lo <= v <= spec.hi):
                    raise GainsError(f"gain {k} = {v!r} of controller {controller} is out of range {spec.lo:g} .. {spec.hi:g}")
            out.update(overrides)
        return out

    def with_overrides(self, **sections: Mapping[str, Any]) -> "WristConfig":
        """A new config with some values replaced, validated like a file."""
        raw = json.loads(json.dumps(self.raw))
        for sec, values in sections.items():
            raw.setdefault(sec, {}).update(values)
        return parse_config(raw, source=self.source + " (overridden)")


def config_hash(raw: Mapping[str, Any]) -> str:
    canon = json.dumps(raw, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()[:16]


def _check(section: str, key: str, value: Any, spec: Spec, source: str) -> Any:
    where = f"{source}: [{section}] {key} = {value!r}"
    if spec.kind is str:
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{where}: expected a non-empty string")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number")
    if spec.kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{where}: expected an integer")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite")
    if (spec.lo is not None and value < spec.lo) or (spec.hi is not None and value > spec.hi):
        why = f": {spec.why}" if spec.why else ""
        raise ConfigError(f"{where}: out of range, allowed {spec.lo:g} .. {spec.hi:g}{why}{_unit_hint(key, value, spec)}")
    return value


def _unit_hint(key: str, value: float, spec: Spec) -> str:
    """A value out of range that would be in range in the unit a user often means instead."""
    for suffix, factor, given, meant in (("_deg", 180.0 / math.pi, "radians", "deg"), ("_m", 1e-3, "millimetres", "m")):
        if key.endswith(suffix) and not key.endswith("_per" + suffix) and spec.lo <= value * factor <= spec.hi:
            return f" ({value:g} looks like {given}: that is {value * factor:.4g} {meant})"
    return ""


def _section(raw: Mapping[str, Any], name: str, schema: Mapping[str, Spec], source: str,
             label: str | None = None) -> dict[str, Any]:
    label = label or name  # (the section as the file spells it: [controller.smc])
    values = raw.get(name)
    if not isinstance(values, Mapping):
        raise ConfigError(f"{source}: missing section [{label}]")
    unknown = sorted(set(values) - set(schema))
    if unknown:
        raise ConfigError(f"{source}: [{label}] has unknown key(s) {', '.join(unknown)}; known: {', '.join(schema)}")
    out = {}
    for key, spec in schema.items():
        if key not in values:
            if spec.required:
                raise ConfigError(f"{source}: [{label}] lacks required key {key}")
            out[key] = spec.default
        else:
            out[key] = _check(label, key, values[key], spec, source)
    return out


def parse_config(raw: Mapping[str, Any], source: str = "<memory>") -> WristConfig:
    unknown = sorted(set(raw) - set(SCHEMA) - {"controller"})
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {', '.join(unknown)}")
    sec = {name: _section(raw, name, schema, source) for name, schema in SCHEMA.items()}
    gains: dict[str, dict[str, float]] = {}
    ctrl = raw.get("controller", {})
    if not isinstance(ctrl, Mapping):
        raise ConfigError(f"{source}: [controller] must be a table of controller sections")
    for cname, values in ctrl.items():
        if cname not in GAIN_SCHEMA:
            raise ConfigError(f"{source}: unknown controller section [controller.{cname}]; known: {', '.join(GAIN_SCHEMA)}")
        gains[cname] = _section(ctrl, cname, GAIN_SCHEMA[cname], source, label=f"controller.{cname}")
    g = Geometry(**sec["geometry"])
    if abs(g.disc_pitch_m * g.disc_count - g.section_length_m) > 1e-6 * g.section_length_m + 1e-9:
        raise ConfigError(
            f"{source}: [geometry] disc_pitch_m = {g.disc_pitch_m} times disc_count = {g.disc_count} "
            f"must equal section_length_m = {g.section_length_m}: the discs are spread evenly over the section "
            f"(disc_pitch_m = {g.section_length_m / g.disc_count:.6g} for these two)"
        )
    if g.tendon_radius_m >= g.section_length_m:
        raise ConfigError(f"{source}: [geometry] tendon_radius_m = {g.tendon_radius_m} must be below section_length_m")
    a = Actuation(**sec["actuation"])
    lim = Limits(**sec["limits"])
    if a.min_tension_n > a.pretension_n:
        raise ConfigError(f"{source}: [actuation] min_tension_n = {a.min_tension_n} must not exceed pretension_n = {a.pretension_n}")
    if a.pretension_n >= lim.tension_max_n:
        raise ConfigError(f"{source}: [actuation] pretension_n = {a.pretension_n} must be below [limits] tension_max_n = {lim.tension_max_n}")
    canonical = dict(sec)
    canonical["controller"] = gains
    warnings = []
    if a.microsteps not in DM542_MICROSTEPS:
        warnings.append(
            f"{source}: [actuation] microsteps = {a.microsteps} is not a DM542 setting "
            f"({', '.join(str(m) for m in sorted(DM542_MICROSTEPS))}): with the driver at another setting, "
            "the spools turn by another angle than the firmware counts")
    if a.steps_per_m > STEPS_PER_M_MEGA:
        fits = sorted(m for m in DM542_MICROSTEPS if a.steps_per_rev * m / (2.0 * math.pi * a.spool_radius_m)
                      <= STEPS_PER_M_MEGA)
        warnings.append(
            f"{source}: [actuation] {a.microsteps} microsteps on a {a.spool_radius_m * 1e3:g} mm spool are "
            f"{a.steps_per_m:,.0f} microsteps per metre of tendon, more than the {STEPS_PER_M_MEGA:,} the Mega keeps "
            "up with at a fast move's start (its four motors and the controller at once): expect tick_overrun there "
            "on the Mega and --port pil; "
            + (f"the largest DM542 setting within it on this spool: {fits[-1]}" if fits else "a larger spool"))
    cfg = WristConfig(
        name=sec["wrist"]["name"],
        geometry=g,
        material=Material(**sec["material"]),
        dynamics=Dynamics(**sec["dynamics"]),
        actuation=a,
        limits=lim,
        gains=gains,
        source=source,
        raw=canonical,
    )
    warnings += _beam_disagrees(cfg)
    return replace(cfg, warnings=tuple(warnings))


# how far [dynamics] stiffness may be from the beam's before the loader says so
STIFFNESS_BEAM_TOLERANCE = 0.10


def _beam_disagrees(cfg: WristConfig) -> list[str]:
    """The stiffness the dynamics use and the Timoshenko beam's (geometry, material) are two values
    of one fact: the plant and the controllers take the first, the TMB (force-ulnar, the force
    plots, the firmware's TMB table) the second. The shipped config makes them agree."""
    from .model import Beam

    beam_k = 1.0 / Beam.from_config(cfg).compliance_rad_per_n
    k = cfg.dynamics.stiffness_n_per_rad
    if abs(k - beam_k) <= STIFFNESS_BEAM_TOLERANCE * beam_k:
        return []
    return [f"{cfg.source}: [dynamics] stiffness_n_per_rad = {k:g} differs from the {beam_k:.4g} N/rad of the Timoshenko "
            f"beam of [geometry] and [material] by {abs(k - beam_k) / beam_k:.0%}: the plant and the controllers take the "
            "first, the TMB (force-ulnar, the force plots, the firmware's TMB table) the second; make them agree "
            "(backbone_diameter_m or youngs_modulus_pa, as the shipped config's comments do)"]


def builtin_config_path(name: str = DEFAULT_CONFIG_NAME) -> Path:
    return Path(str(resources.files("wristctl") / "configs" / f"{name}.toml"))


def builtin_names() -> list[str]:
    folder = resources.files("wristctl") / "configs"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_config(path_or_name: str | Path | None = None) -> WristConfig:
    """Load a config from a file path, or a shipped config by name (default: prisma-wrist)."""
    if path_or_name is None:
        path_or_name = DEFAULT_CONFIG_NAME
    p = Path(path_or_name)
    if not p.exists() and isinstance(path_or_name, str) and path_or_name in builtin_names():
        p = builtin_config_path(path_or_name)
    if not p.exists():
        raise ConfigError(f"config {str(path_or_name)!r} not found: give a TOML file path or one of {', '.join(builtin_names())}")
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read: {exc}") from None
    return parse_config(raw, source=str(p))
