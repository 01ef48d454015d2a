"""CSV batches: one sample per row in, the same rows with zeta, zeta_s and status out.

Used by ``auger-uq solve --batch IN.csv --out OUT.csv``. A row with a bad value
(not a number, out of range, unknown soil) gets status ``invalid_input`` and
empty results; it never stops the file.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .atomic import atomic_write
from .batch import BatchOptions, solve_batch
from .params import SOILS, InputError
from .status import STATUS_MEANINGS, Status

OPTIONAL_COLUMNS: tuple[str, ...] = (
    "soil", "rpm", "mu_s", "mu_0", "mu_2", "eta", "I_0", "rho", "gravity",
)
OUTPUT_COLUMNS: tuple[str, ...] = ("zeta", "zeta_steady", "status")


def _parse(text: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return math.nan
    return value if math.isfinite(value) else math.nan


def solve_csv(
    in_path: str | Path,
    out_path: str | Path,
    *,
    friction: str = "mu_i",
    options: BatchOptions | None = None,
) -> dict[str, int]:
    """Solve every row of ``in_path`` and write ``out_path`` atomically.

    Parameters
    ----------
    in_path : path
        CSV with a header; column ``gamma`` [-] required; optional columns
        ``soil`` (I or II, default II), ``rpm`` [rev/min], ``mu_s``, ``mu_0``,
        ``mu_2``, ``I_0`` [-], ``eta`` [m], ``rho`` [kg/m^3], ``gravity`` [m/s^2]
        override the preset per row.
    out_path : path
        Output CSV: the input columns plus ``zeta``, ``zeta_steady``, ``status``.
    friction : {"mu_i", "constant"}
        Friction law.
    options : BatchOptions, optional
        Batch-solver settings.

    Returns
    -------
    dict
        Row count per status name.

    Raises
    ------
    InputError
        Unreadable or empty file, no ``gamma`` column, unwritable output.
    """
    in_path, out_path = Path(in_path), Path(out_path)
    try:
        with in_path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            header = list(reader.fieldnames or [])
            rows = list(reader)
    except FileNotFoundError:
        raise InputError(f"--batch: file not found: {in_path}") from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise InputError(f"--batch: cannot read {in_path}: {err}") from None
    if "gamma" not in header:
        raise InputError(f"--batch: {in_path} needs a 'gamma' column (header: {header})")
    n = len(rows)
    if n == 0:
        raise InputError(f"--batch: {in_path} has no data rows")
    gamma = np.array([_parse(r["gamma"]) for r in rows])
    kw: dict[str, object] = {}
    soil = np.array([(r.get("soil") or "II").strip() for r in rows], dtype=object)
    kw["soil"] = soil
    for col in OPTIONAL_COLUMNS[1:]:
        if col in header:
            vals = [(r.get(col) or "").strip() for r in rows]
            if col in ("rpm", "gravity"):
                default = {"rpm": 120.0, "gravity": 9.81}[col]
                kw[col] = np.array([_parse(v) if v else default for v in vals])
            elif all(vals):
                kw[col] = np.array([_parse(v) for v in vals])
            else:  # blank cells take the preset's value
                kw[col] = np.array([
                    _parse(v) if v else getattr(SOILS.get(s, SOILS["II"]), col, math.nan)
                    for v, s in zip(vals, soil, strict=True)
                ])
    # A non-number in any given column marks the row invalid (NaN -> INVALID_INPUT).
    res = solve_batch(gamma, friction=friction, options=options, **kw)
    counts: dict[str, int] = {}
    out_rows = []
    for k, r in enumerate(rows):
        st = STATUS_MEANINGS[int(res.status[k])]
        counts[st] = counts.get(st, 0) + 1
        z, zs = res.zeta[k], res.zeta_steady[k]
        out_rows.append({**{h: r.get(h, "") for h in header},
                         "zeta": "" if not math.isfinite(z) else repr(float(z)),
                         "zeta_steady": "" if not math.isfinite(zs) else repr(float(zs)),
                         "status": st})
    _write_atomic(out_path, header + [c for c in OUTPUT_COLUMNS if c not in header], out_rows)
    return counts


def _write_atomic(path: Path, columns: list[str], rows: list[dict]) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            w.writerows(rows)

    try:
        atomic_write(path, write)
    except OSError as err:
        raise InputError(f"--out: cannot write to {path.parent}: {err.strerror}") from None


__all__ = ["OPTIONAL_COLUMNS", "OUTPUT_COLUMNS", "Status", "solve_csv"]
