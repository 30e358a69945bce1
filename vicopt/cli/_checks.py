"""Checks of numeric command-line options shared by the commands (one-line errors, exit 2)."""

from __future__ import annotations

import math
from typing import Optional

from ..errors import InputError


def check_rtol(value: float, option: str = "--rtol") -> float:
    """A checker tolerance: finite, 0 <= rtol < 1 (rtol >= 1 or inf would certify anything)."""
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise InputError(option, value, "must be a finite number with 0 <= rtol < 1")
    return value


def check_alpha(value: Optional[float], option: str = "--alpha") -> Optional[float]:
    """alpha of V2 [1/s]: absent, or a finite number > 0."""
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise InputError(option, value, "must be a finite number > 0 [1/s]")
    return value
