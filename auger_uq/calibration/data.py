"""The measurements file of a calibration study: measured zeta(gamma), one drilled core a row.

A CSV file with a header row. Required columns ``gamma`` (speed ratio
omega b / (2 pi v) [-], in (1, 1000]) and ``zeta`` (measured sampling
efficiency [-], a fraction in [0, 1.5]; values a little above 1 are
legitimate measurements, 93 for 93 % is not). Optional columns, a blank
cell taking the study's value: ``rpm`` [rev/min] (in [1, 1000]),
``gravity`` [m/s^2] (in [0.1, 100]), ``depth`` [m] (in [0.1, 10]) and
``sigma`` (the standard deviation of that measurement [-], in [1e-6, 1.5];
blank: the study's noise model); the ranges of the study file's ``[model]``
keys, so that a subnormal or absurd cell (1e-320, 1e300) is refused.
Lines starting with ``#`` are comments (e.g. a note that the data are
synthetic). Every problem raises :class:`DataError` with one line naming
the file, the line, the column and the valid range. The file is read once:
:class:`Measurements` keeps its text (stored in the dataset).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from auger_uq._base.atomic import atomic_write
from auger_uq._base.errors import StudyError

REQUIRED_COLUMNS: tuple[str, ...] = ("gamma", "zeta")
OPTIONAL_COLUMNS: tuple[str, ...] = ("rpm", "gravity", "depth", "sigma")
MIN_POINTS = 2

ZETA_MAX = 1.5
"""Largest accepted measured zeta: a fraction (a little above 1 is possible, 93 is percent)."""

_CHECKS = {
    # column -> (check, valid-range text)
    "gamma": (lambda v: 1.0 < v <= 1000.0,
              "in (1, 1000] (gamma <= 1 is the choking regime the paper excludes)"),
    "zeta": (lambda v: 0.0 <= v <= ZETA_MAX, f"in [0, {ZETA_MAX:g}] (a fraction)"),
    "rpm": (lambda v: 1.0 <= v <= 1000.0, "in [1, 1000] rev/min"),
    "gravity": (lambda v: 0.1 <= v <= 100.0, "in [0.1, 100] m/s^2"),
    "depth": (lambda v: 0.1 <= v <= 10.0, "in [0.1, 10] m"),
    "sigma": (lambda v: 1e-6 <= v <= ZETA_MAX,
              f"in [1e-6, {ZETA_MAX:g}] (standard deviation of zeta)"),
}


class DataError(StudyError):
    """A measurements file that cannot be used; one line naming file, line and column."""


@dataclass(frozen=True)
class Measurements:
    """Measured zeta at known drive conditions, one entry per data point.

    Attributes
    ----------
    gamma : ndarray, shape (point,)
        Speed ratio [-].
    zeta : ndarray, shape (point,)
        Measured sampling efficiency [-].
    rpm : ndarray, shape (point,)
        Rotation rate [rev/min].
    gravity : ndarray, shape (point,)
        g [m/s^2].
    depth : ndarray, shape (point,)
        Drilled depth H [m].
    sigma : ndarray, shape (point,)
        Standard deviation of each measurement [-]; NaN: the study's noise model.
    source : str
        Where the data came from (the file path, or a description).
    text : str
        The file's text as read (empty for data built in code).
    lines : tuple of int
        The file's line number of each point (empty for data built in code).
    """

    gamma: NDArray[np.float64]
    zeta: NDArray[np.float64]
    rpm: NDArray[np.float64]
    gravity: NDArray[np.float64]
    depth: NDArray[np.float64]
    sigma: NDArray[np.float64]
    source: str = ""
    text: str = ""
    lines: tuple[int, ...] = ()

    @property
    def n(self) -> int:
        """Number of data points."""
        return int(self.gamma.size)

    def with_zeta(self, zeta: NDArray[np.float64], source: str = "") -> Measurements:
        """The same drive conditions with other zeta values (synthetic data sets)."""
        return Measurements(self.gamma, np.asarray(zeta, dtype=float).copy(), self.rpm,
                            self.gravity, self.depth, self.sigma, source or self.source,
                            self.text if not source else "", self.lines)

    def where(self, k: int) -> str:
        """``"FILE: line N"`` of point ``k`` (``"point k"`` for data built in code)."""
        return f"{self.source}: line {self.lines[k]}" if self.lines else f"point {k}"


def measurements(gamma: NDArray[np.float64] | list[float], zeta=None, *, rpm: float = 120.0,
                 gravity: float = 9.81, depth: float = 1.0, sigma=None,
                 source: str = "") -> Measurements:
    """Build :class:`Measurements` from arrays (scalars broadcast over the points).

    Parameters
    ----------
    gamma : array_like
        Speed ratios [-].
    zeta : array_like, optional
        Measured efficiencies [-] (NaN when omitted, e.g. before simulating data).
    rpm, gravity, depth : float or array_like
        Drive conditions [rev/min], [m/s^2], [m].
    sigma : float or array_like, optional
        Per-point standard deviation [-]; None: the study's noise model.
    source : str
        Description of the data.
    """
    g = np.atleast_1d(np.asarray(gamma, dtype=float))

    def full(v) -> NDArray[np.float64]:
        return np.broadcast_to(np.asarray(np.nan if v is None else v, dtype=float),
                               g.shape).copy()

    return Measurements(g, full(zeta), full(rpm), full(gravity), full(depth), full(sigma),
                        source)


def read_measurements(path: str | Path, *, rpm: float, gravity: float, depth: float,
                      where: str = "") -> Measurements:
    """Read and validate a measurements CSV.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    rpm, gravity, depth : float
        The study's values for blank or absent optional columns [rev/min], [m/s^2], [m].
    where : str
        Prefix naming the study key that gave the path (for a missing file).

    Returns
    -------
    Measurements

    Raises
    ------
    DataError
        ``FILE: line N, column C: problem (valid: ...)``: missing file, missing,
        unknown or duplicate column, a non-numeric, non-finite or out-of-range
        value (zeta above 1.5: "zeta is a fraction"), a blank required cell, a NUL
        byte, fewer than 2 data rows.
    """
    path = Path(path)
    name = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{name}: data file not found" + (f" ({where})" if where else "")
                        ) from None
    except IsADirectoryError:
        raise DataError(f"{name}: is a directory, not a data file") from None
    except UnicodeDecodeError:
        raise DataError(f"{name}: not UTF-8 text") from None
    except OSError as err:
        raise DataError(f"{name}: cannot read data file ({err.strerror})") from None
    return parse_measurements(text, name, rpm=rpm, gravity=gravity, depth=depth)


def _nul_check(text: str, name: str) -> None:
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise DataError(f"{name}: line {line}: a NUL byte (the file is not a text CSV; "
                        "save it as plain UTF-8 text)")


def _number(cell: str, col: str, line: int, name: str) -> float:
    ok, text_ok = _CHECKS[col]
    try:
        v = float(cell)
    except ValueError:
        raise DataError(f"{name}: line {line}, column {col}: {cell!r} is not a number "
                        f"(valid: {text_ok})") from None
    if col == "zeta" and math.isfinite(v) and v > ZETA_MAX:
        example = f"{v / 100:g}, not {cell}" if v <= 100 else "0.93, not 93"
        raise DataError(f"{name}: line {line}, column zeta: {cell} is above {ZETA_MAX:g}: zeta "
                        f"is a fraction ({example}), in [0, {ZETA_MAX:g}]")
    if not math.isfinite(v) or not ok(v):
        raise DataError(f"{name}: line {line}, column {col}: must be finite and "
                        f"{text_ok}, got {cell}")
    return v


def parse_measurements(text: str, name: str, *, rpm: float, gravity: float, depth: float
                       ) -> Measurements:
    """Validate and parse the text of a measurements CSV (see :func:`read_measurements`).

    Parameters
    ----------
    text : str
        The file's text.
    name : str
        The file's name (for messages and ``source``).
    rpm, gravity, depth : float
        The study's values for blank or absent optional columns [rev/min], [m/s^2], [m].

    Returns
    -------
    Measurements
        With ``text`` and the line number of every point.
    """
    _nul_check(text, name)
    try:
        rows = [(k + 1, r) for k, r in enumerate(csv.reader(text.splitlines()))]
    except csv.Error as err:  # e.g. a field beyond the csv module's size limit
        raise DataError(f"{name}: not a readable CSV file ({err})") from None
    rows = [(k, [c.strip() for c in r]) for k, r in rows
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise DataError(f"{name}: no header row (required columns: "
                        f"{', '.join(REQUIRED_COLUMNS)})")
    header_line, header = rows[0]
    valid = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
    for col in header:
        if col not in valid:
            raise DataError(f"{name}: line {header_line}, column {col!r}: unknown column "
                            f"(valid: {', '.join(valid)})")
        if header.count(col) > 1:
            raise DataError(f"{name}: line {header_line}, column {col}: given twice")
    for col in REQUIRED_COLUMNS:
        if col not in header:
            raise DataError(f"{name}: line {header_line}, column {col}: missing (required "
                            f"columns: {', '.join(REQUIRED_COLUMNS)})")
    defaults = {"rpm": rpm, "gravity": gravity, "depth": depth, "sigma": math.nan}
    values: dict[str, list[float]] = {c: [] for c in valid}
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise DataError(f"{name}: line {line}: {len(row)} cells, the header has "
                            f"{len(header)} ({', '.join(header)})")
        for col in valid:
            if col not in header:
                values[col].append(defaults[col])
                continue
            cell = row[header.index(col)]
            if cell == "":
                if col in REQUIRED_COLUMNS:
                    raise DataError(f"{name}: line {line}, column {col}: blank (a number "
                                    f"{_CHECKS[col][1]} is required)")
                values[col].append(defaults[col])
                continue
            values[col].append(_number(cell, col, line, name))
    n = len(rows) - 1
    if n < MIN_POINTS:
        raise DataError(f"{name}: line {rows[-1][0]}: {n} data row(s), at least {MIN_POINTS} "
                        "are needed")
    arr = {c: np.asarray(v, dtype=float) for c, v in values.items()}
    return Measurements(arr["gamma"], arr["zeta"], arr["rpm"], arr["gravity"], arr["depth"],
                        arr["sigma"], name, text, tuple(line for line, _ in rows[1:]))


def write_measurements(path: str | Path, data: Measurements, comments: list[str] | tuple = ()
                       ) -> Path:
    """Write measurements as CSV (``# `` comment lines first), atomically.

    Columns gamma and zeta, plus rpm, gravity, depth and sigma where they are not
    all equal to the given defaults (rpm, gravity and depth are always written).
    """
    lines = [f"# {c}" for c in comments]
    cols = ["gamma", "zeta", "rpm", "gravity", "depth"]
    if np.isfinite(data.sigma).any():
        cols.append("sigma")
    lines.append(",".join(cols))
    for k in range(data.n):
        cells = []
        for c in cols:
            v = float(getattr(data, c)[k])
            cells.append("" if math.isnan(v) else repr(v) if c == "zeta" else f"{v:g}")
        lines.append(",".join(cells))
    text = "\n".join(lines) + "\n"
    return atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text))
