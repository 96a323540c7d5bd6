"""The one SI -> raw rounding rule of the protocol (used by messages, params and codegen)."""
from __future__ import annotations

import math


def round_away(x: float) -> int:
    """Nearest integer, ties away from zero (symmetric for positive and negative values)."""
    return int(math.copysign(math.floor(abs(x) + 0.5), x))
