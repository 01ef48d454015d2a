"""CSV batches: one sample per row in, the same rows with zeta, zeta_s and status out.

Used by ``auger-uq solve --batch IN.csv --out OUT.csv``. A row with a bad value
(not a number, out of range, unknown soil) gets status ``invalid_input`` and
empty results; it never stops the file. A file that would lose data is refused
before anything is solved, with one line naming the file, the row and the column:
a duplicate column name, an input column named like an output column
(:data:`OUTPUT_COLUMNS`), a column without a name, a row with more fields than the
header. A UTF-8 byte-order mark and spaces around the header names are accepted.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from auger_uq._base.atomic import OutputError, atomic_write, check_target, probe_directory
from auger_uq._base.interrupt import MAX_SOLVES_PER_CALL, deferred_interrupt
from auger_uq._base.status import STATUS_MEANINGS, Status
from auger_uq.model.batch import BatchOptions, BatchResult, solve_batch
from auger_uq.model.params import SOILS, Geometry, InputError

OPTIONAL_COLUMNS: tuple[str, ...] = (
    "soil", "rpm", "mu_s", "mu_0", "mu_2", "eta", "I_0", "rho", "gravity", "r_i", "r_o", "pitch",
)
DRILL_COLUMNS: tuple[str, ...] = ("r_i", "r_o", "pitch")
"""Per-row drill [m]; a blank cell takes the paper's (:class:`auger_uq.model.params.Geometry`)."""
OUTPUT_COLUMNS: tuple[str, ...] = ("zeta", "zeta_steady", "status")
DEFAULT_DRILL: dict[str, float] = {name: getattr(Geometry(), name) for name in DRILL_COLUMNS}


def _parse(text: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError, OverflowError):
        return math.nan
    return value if math.isfinite(value) else math.nan


def read_table(in_path: str | Path) -> tuple[list[str], list[list[str]]]:
    """The header (names stripped of spaces) and the data rows of a CSV file.

    Blank lines are skipped; a row shorter than the header is padded with blank cells.

    Raises
    ------
    InputError
        ``--batch: FILE row R column C: ...``: unreadable file, no header, a column
        without a name, a duplicate name, a name of an output column, a row with
        more fields than the header, no data rows.
    """
    in_path = Path(in_path)
    where = f"--batch: {in_path}"
    try:
        with in_path.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header: list[str] | None = None
            rows: list[list[str]] = []
            for record in reader:
                if not record or (len(record) == 1 and not record[0].strip()):
                    continue  # a blank line
                if header is None:
                    header = [name.strip() for name in record]
                    _check_header(where, header)
                    continue
                if len(record) > len(header):
                    extra = [c for c in record[len(header):] if c.strip()]
                    if extra:
                        raise InputError(
                            f"{where} row {reader.line_num} column {len(header) + 1}: "
                            f"{len(record)} fields but the header has {len(header)} "
                            f"(extra value {extra[0]!r} would be lost)")
                    record = record[:len(header)]
                rows.append(record + [""] * (len(header) - len(record)))
    except FileNotFoundError:
        raise InputError(f"{where}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{where}: is a directory (valid: a CSV file)") from None
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        message = getattr(err, "strerror", None) or str(err).splitlines()[0]
        raise InputError(f"{where}: cannot read: {message}") from None
    if header is None:
        raise InputError(f"{where}: empty file (valid: a header with a 'gamma' column, "
                         "then one row per sample)")
    if not rows:
        raise InputError(f"{where}: has no data rows")
    return header, rows


def _check_header(where: str, header: list[str]) -> None:
    seen: dict[str, int] = {}
    for j, name in enumerate(header, start=1):
        if not name:
            raise InputError(f"{where} row 1 column {j}: no column name (valid: every column "
                             "named, e.g. gamma, soil, rpm)")
        if name in OUTPUT_COLUMNS:
            raise InputError(f"{where} row 1 column {j}: {name!r} is an output column and "
                             "would be overwritten (valid: any name but "
                             f"{', '.join(OUTPUT_COLUMNS)})")
        if name in seen:
            raise InputError(f"{where} row 1 column {j}: duplicate column name {name!r} "
                             f"(also column {seen[name]}; valid: distinct names)")
        seen[name] = j
    if "gamma" not in seen:
        raise InputError(f"{where} row 1: needs a 'gamma' column (header: {header})")


def check_output_csv(out_path: str | Path, in_path: str | Path | None = None) -> None:
    """Refuse an ``--out`` that is not a regular file or a new path, or is the input itself.

    Raises
    ------
    OutputError
        One line naming ``--out``.
    """
    if not str(out_path).strip():
        raise OutputError(f"--out: must be a file path, got {str(out_path)!r}")
    out_path = Path(out_path)
    check_target(out_path, "--out")
    if in_path is not None and out_path.exists():
        try:
            same = os.path.samefile(in_path, out_path)
        except OSError:
            same = False
        if same:
            raise OutputError(f"--out: {out_path} is the input file --batch; the output would "
                              "replace it (valid: another path)")
    probe_directory(out_path.parent, "--out")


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
        override the preset per row, ``r_i``, ``r_o``, ``pitch`` [m] the paper's
        drill (a blank cell: the paper's value; a bad drill or an eta outside
        (0, r_o - r_i): ``invalid_input``); other columns are copied to the output.
    out_path : path
        Output CSV: the input columns plus ``zeta``, ``zeta_steady``, ``status``;
        a regular file (replaced) or a new path.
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
        Unreadable or empty file, no ``gamma`` column, a header or row that would
        lose data (:func:`read_table`), an unwritable or unsafe output
        (:func:`check_output_csv`); nothing is solved then.
    KeyboardInterrupt
        Ctrl-C, raised between two compiled calls of at most
        :data:`~auger_uq._base.interrupt.MAX_SOLVES_PER_CALL` rows; nothing is written.
    """
    check_output_csv(out_path, in_path)
    in_path, out_path = Path(in_path), Path(out_path)
    header, records = read_table(in_path)
    rows = [dict(zip(header, r, strict=True)) for r in records]
    gamma = np.array([_parse(r["gamma"]) for r in rows])
    kw: dict[str, object] = {}
    soil = np.array([(r.get("soil") or "II").strip() or "II" for r in rows], dtype=object)
    kw["soil"] = soil
    for col in OPTIONAL_COLUMNS[1:]:
        if col in header:
            vals = [(r.get(col) or "").strip() for r in rows]
            if col in ("rpm", "gravity", *DRILL_COLUMNS):
                default = {"rpm": 120.0, "gravity": 9.81, **DEFAULT_DRILL}[col]
                kw[col] = np.array([_parse(v) if v else default for v in vals])
            elif all(vals):
                kw[col] = np.array([_parse(v) for v in vals])
            else:  # blank cells take the preset's value
                kw[col] = np.array([
                    _parse(v) if v else getattr(SOILS.get(s, SOILS["II"]), col, math.nan)
                    for v, s in zip(vals, soil, strict=True)
                ])
    # A non-number in any given column marks the row invalid (NaN -> INVALID_INPUT).
    res = _solve_bounded(gamma, friction, options, kw)
    counts: dict[str, int] = {}
    out_rows = []
    for k, r in enumerate(rows):
        st = STATUS_MEANINGS[int(res.status[k])]
        counts[st] = counts.get(st, 0) + 1
        z, zs = res.zeta[k], res.zeta_steady[k]
        out_rows.append({**r,
                         "zeta": "" if not math.isfinite(z) else repr(float(z)),
                         "zeta_steady": "" if not math.isfinite(zs) else repr(float(zs)),
                         "status": st})
    _write_atomic(out_path, header + list(OUTPUT_COLUMNS), out_rows)
    return counts


def _solve_bounded(gamma: np.ndarray, friction: str, options: BatchOptions | None,
                   kw: dict[str, object]) -> BatchResult:
    """:func:`solve_batch` in calls of at most MAX_SOLVES_PER_CALL rows, Ctrl-C between."""
    n = gamma.size
    parts = []
    with deferred_interrupt() as interrupts:
        for start in range(0, n, MAX_SOLVES_PER_CALL):
            interrupts.check()
            part = slice(start, start + MAX_SOLVES_PER_CALL)
            parts.append(solve_batch(gamma[part], friction=friction, options=options,
                                     **{k: np.asarray(v)[part] for k, v in kw.items()}))
    if len(parts) == 1:
        return parts[0]
    return BatchResult(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                          for f in dataclasses.fields(BatchResult)})


def _write_atomic(path: Path, columns: list[str], rows: list[dict]) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            w.writerows(rows)

    try:
        check_target(path, "--out")  # still safe after the solve
        atomic_write(path, write)
    except OutputError as err:
        raise OutputError(f"--out: {str(err).removeprefix('--out: ')}") from None


__all__ = ["OPTIONAL_COLUMNS", "OUTPUT_COLUMNS", "Status", "check_output_csv", "read_table",
           "solve_csv"]
