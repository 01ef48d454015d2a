"""Small checks of the values a study file or a CSV cell gives (one rule each).

The study-file schemas (:mod:`auger_uq.spec.study_file`, :mod:`auger_uq.spec.plan`,
:mod:`auger_uq.calibration.schema`) and the CSV batches (:mod:`auger_uq.run.tables`)
check their values with these, so that a value one of them accepts the others accept.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable


def is_subnormal(x: float) -> bool:
    """``0 < |x| < 2.2e-308``: a subnormal float (it passes ``> 0`` and divides to inf)."""
    return 0 < abs(x) < sys.float_info.min


def is_number(x: object) -> bool:
    """A finite int or float, not a bool, not subnormal, and within the float range.

    An integer beyond the float range (TOML allows any length) is not a number here, rather
    than an OverflowError in :func:`math.isfinite`.
    """
    if not isinstance(x, int | float) or isinstance(x, bool):
        return False
    try:
        return math.isfinite(x) and not is_subnormal(x)
    except OverflowError:  # an integer beyond the float range
        return False


def in_range(lo: float, hi: float) -> Callable[[float], bool]:
    """The check ``lo <= v <= hi`` (closed interval; False for NaN)."""
    return lambda v: lo <= v <= hi
