"""Report tables: every cell a value of the dataset looked up by its row's and column's labels.

A :class:`Table` is built from a dataset, never from the order of a dict or a list: its rows
and columns are labels (a gamma, a parameter, a soil), and each cell is produced by a
function of those labels that reads ``ds[var].sel(...)``. The number formats follow one rule
(:func:`estimate_text`): a half-width to two significant digits and its estimate to the same
decimal place, and a flagged value is never printed as a number (:func:`flagged_text`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from auger_uq.uq.diagnostics import MAX_CONF_HALF_WIDTH


@dataclass(frozen=True)
class Table:
    """A markdown table whose cells are functions of (row label, column label).

    Parameters
    ----------
    corner : str
        Header of the label column.
    rows : sequence of (label, text)
        Each row's label (passed to ``cell``) and the text printed for it.
    columns : sequence of (label, text)
        Each column's label and header text.
    cell : callable
        ``cell(row_label, column_label) -> str``.
    """

    corner: str
    rows: Sequence[tuple[Hashable, str]]
    columns: Sequence[tuple[Hashable, str]]
    cell: Callable[[Hashable, Hashable], str]

    def markdown(self) -> list[str]:
        """The table as markdown lines (header, separator, one line per row)."""
        lines = ["| " + " | ".join([self.corner, *(text for _, text in self.columns)]) + " |",
                 "|---" * (len(self.columns) + 1 + self.corner.count("|")) + "|"]
        for row, text in self.rows:
            lines.append("| " + " | ".join([text, *(self.cell(row, col)
                                                    for col, _ in self.columns)]) + " |")
        return lines


def decimals_of(half: float) -> int:
    """Decimal places that show ``half`` to two significant digits (at least 0)."""
    if not np.isfinite(half) or half <= 0.0:
        return 3
    return max(0, 1 - math.floor(math.log10(half)))


def estimate_text(value: float, half: float) -> str:
    """``0.2698 ± 0.0023``: the half-width to two significant digits, the estimate to its
    last decimal place; ``n/a`` when the estimate is not finite."""
    if not np.isfinite(value):
        return "n/a"
    if not np.isfinite(half):
        return f"{value:.3f}"
    nd = decimals_of(half)
    return f"{value:.{nd}f} ± {half:.{nd}f}" if half > 0 else f"{value:.3f} ± 0"


def flag_reason(value: float, half: float) -> str:
    """Why an index is flagged, in words (the rule of
    :data:`auger_uq.uq.diagnostics.UNRELIABLE_RULE`)."""
    h = 0.0 if not np.isfinite(half) else half
    if not np.isfinite(value):
        return "not computed"
    if value + h < 0.0:
        return "below 0 beyond its interval"
    if value - h > 1.0:
        return "above 1 beyond its interval"
    if h > MAX_CONF_HALF_WIDTH:
        return f"interval wider than ±{MAX_CONF_HALF_WIDTH:g}"
    if value - h < 0.0 < value + h:
        return "not distinguishable from 0"
    return "first order above total beyond both intervals"


def flagged_text(value: float, half: float) -> str:
    """The cell of a flagged index: ``unreliable (reason)``, or ``~0 (interval covers 0)``."""
    reason = flag_reason(value, half)
    if reason == "not distinguishable from 0":
        return "~0 (interval covers 0)"
    return f"unreliable ({reason})"


def index_cell(ds: xr.Dataset, index: str, **labels: object) -> str:
    """``ds[index]`` ± ``ds[index_conf]`` at ``labels``, or its flag
    (``ds[index_unreliable]``)."""
    value = float(ds[index].sel(labels))
    half = float(ds[f"{index}_conf"].sel(labels))
    flag = f"{index}_unreliable"
    if flag in ds and bool(ds[flag].sel(labels)):
        return flagged_text(value, half)
    return estimate_text(value, half)


def number_text(value: float | None, spec: str = ".3f", missing: str = "n/a") -> str:
    """``format(value, spec)``; ``missing`` for None, NaN and inf."""
    if value is None or not np.isfinite(value):
        return missing
    return format(value, spec)
