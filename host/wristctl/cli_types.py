"""Option types the commands share."""
from __future__ import annotations

import math

import click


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
