"""Type checks shared by every validation in the package (configs, sweep files, models, envs).

Python's ``bool`` is an ``int`` (``True + 1 == 2``), so ``num_experts=True`` would pass an
``isinstance(value, int)`` test and build one expert. These helpers refuse bools, accept
numpy scalars (what YAML-free code and arrays hand over), and leave the wording of the
error to the caller, which knows the option's name::

    if not is_int(value, minimum=1):
        raise ValueError(f"MoEGuideConfig.moe_guide(gap={value!r}): must be an integer >= 1")
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["is_int", "is_number", "float32_overflow"]


def is_int(value: Any, *, minimum: int | None = None) -> bool:
    """``value`` is an integer (Python or numpy, not a bool), ``>= minimum`` if given."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        return False
    return minimum is None or value >= minimum


def is_number(
    value: Any,
    *,
    finite: bool = True,
    positive: bool = False,
    low: float | None = None,
    high: float | None = None,
) -> bool:
    """``value`` is a real number (int or float, Python or numpy, not a bool).

    Args:
        finite: Refuse inf and NaN.
        positive: Require ``value > 0``.
        low, high: Require ``low < value < high`` (open bounds; each only if given).
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        return False
    if (finite or positive or low is not None or high is not None) and math.isnan(value):
        return False
    if finite and not math.isfinite(value):
        return False
    if positive and not value > 0:
        return False
    return (low is None or value > low) and (high is None or value < high)


def float32_overflow(values: np.ndarray) -> tuple[int, int, float] | None:
    """``(row, column, value)`` of the first finite entry of a 2-D array too large for float32; None if every
    entry fits.

    Casting such a value to float32 gives inf, which would then be reported as an inf in the data.
    """
    values = np.asarray(values)
    if values.dtype.kind != "f" or values.dtype.itemsize <= 4:
        return None
    big = np.isfinite(values) & (np.abs(values) > np.finfo(np.float32).max)
    if not big.any():
        return None
    row, col = (int(v[0]) for v in np.nonzero(big))
    return row, col, float(values[row, col])
