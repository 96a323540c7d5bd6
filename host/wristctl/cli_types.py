"""Option types the commands share."""
from __future__ import annotations

import contextlib
import functools
import math
import signal
import sys
import threading

import click

from .config import ConfigError, GainsError, WristConfig, load_config
from .trajectories import DURATION_MAX_S, TrajectorySpecError


class FiniteRange(click.FloatRange):
    """A float range that also refuses nan and inf (click's lets nan through: it compares false)."""

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return rv


def warn_config(cfg) -> None:
    """Print what the wrist config's loader found doubtful (WristConfig.warnings), on stderr."""
    for w in cfg.warnings:
        click.echo(f"wristctl: warning: {w}", err=True)


def load_config_or_exit(path) -> WristConfig:
    """A command's --config, its warnings printed; one that does not load is one line, exit 1."""
    try:
        cfg = load_config(path)
    except ConfigError as exc:
        raise click.ClickException(str(exc)) from None
    warn_config(cfg)
    return cfg


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C raises KeyboardInterrupt, so that the same cleanup runs (a
    twin stopped, an empty run folder removed); the exit code is 143 (128 + SIGTERM)."""

    exit_code = 128 + signal.SIGTERM


def interrupted_exit_code(exc: BaseException | None) -> int:
    return getattr(exc, "exit_code", 128 + signal.SIGINT)


@contextlib.contextmanager
def _sigterm_raises():
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(_signum, _frame):
        raise Terminated

    old = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def sigterm_as_interrupt(command):
    """A command function that SIGTERM stops as Ctrl-C does (Terminated), instead of the
    default: the process gone at once, with no cleanup and no word (`run`: an empty run folder
    left saying 'running')."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        with _sigterm_raises():
            return command(*args, **kwargs)

    return wrapper


def exit_interrupted(message: str, exc: BaseException | None = None) -> None:
    """After Ctrl-C: the message on stderr, exit 130 (128 + SIGINT, the shell's convention; 143 for
    `exc` Terminated, SIGTERM). A second Ctrl-C is ignored from here on: it would interrupt the exit
    (threads joined, files closed) with a traceback or leave by the signal instead of 130."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    click.echo(message, err=True)
    sys.exit(interrupted_exit_code(exc))


def warn_gains_config(path, result: dict, cfg) -> None:
    """A tune result (`wristctl tune --out`) used on another wrist config than it was tuned on: a
    warning naming both (its gains were the best for that wrist's model, not necessarily for this)."""
    settings = result.get("settings")
    tuned = settings.get("config_hash") if isinstance(settings, dict) else None
    if isinstance(tuned, str) and tuned != cfg.hash:
        on = settings.get("config") or "another config"
        click.echo(f"wristctl: warning: {path} was tuned on {on} (hash {tuned[:8]}), not on {cfg.label} (hash "
                   f"{cfg.hash[:8]}): its gains may not suit this wrist (tune again with --config, or pass the "
                   "config it was tuned on)", err=True)


def gains_text(gains: dict[str, float]) -> str:
    """'lam = 30, ki = 225, ...': a gain set as sim's first line and tune's result show it."""
    return ", ".join(f"{k} = {v:.6g}" for k, v in gains.items())


def as_click_error(exc: Exception, trajectory_hint: str = "--trajectory", prefix: str = "") -> click.ClickException:
    """A command's error as click's: a bad trajectory spec or gain override is a usage error (exit 2,
    naming the option, as click's own checks of a value), anything else a failure (exit 1)."""
    if isinstance(exc, TrajectorySpecError):
        return click.BadParameter(str(exc), param_hint=f"'{trajectory_hint}'")
    if isinstance(exc, GainsError):
        return click.BadParameter(str(exc), param_hint="'--gains'")
    return click.ClickException(f"{prefix}{exc}")


# --duration's range: a trajectory's (trajectories.DURATION_MAX_S)
DURATION = FiniteRange(min=0, min_open=True, max=DURATION_MAX_S)
DURATION_HELP = f"override the trajectory's duration (s, up to {DURATION_MAX_S:g})"
