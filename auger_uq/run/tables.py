"""CSV batches: one sample per row in, the same rows with zeta, zeta_s, status and reason out.

Used by ``auger-uq solve --batch IN.csv --out OUT.csv``. Every column is one the single
solve takes (:data:`INPUT_COLUMNS`) or a column of the user's own, named with the prefix
:data:`USER_PREFIX` (``x_id``, ``x_note``) and copied to the output unread; any other name
is refused with the nearest valid one ("did you mean eta?"), since a typo (``Eta``,
``mu0``) would otherwise be echoed while the preset's value is used. A row with a bad
value (not a number, out of range, unknown soil) gets status ``invalid_input``, empty
results and its ``reason`` (the single solve's message for it); it never stops the
file. A file that would lose data is refused before anything is solved, with one line
naming the file, the row and the column: a duplicate column name, an input column named
like an output column (:data:`OUTPUT_COLUMNS`), a column without a name, a row with more
fields than the header. A UTF-8 byte-order mark and spaces around the header names are
accepted; a header with ``;`` and no ``,`` is read (and written) semicolon-separated.
The file must be a regular file of at most
:data:`~auger_uq._base.inputs.CSV_MAX_BYTES` (a FIFO or device is refused unread).
"""

from __future__ import annotations

import csv
import dataclasses
import difflib
import io
import math
import os
from pathlib import Path

import numpy as np

from auger_uq._base.atomic import OutputError, atomic_write, check_target, probe_directory
from auger_uq._base.inputs import CSV_MAX_BYTES, open_input
from auger_uq._base.interrupt import MAX_SOLVES_PER_CALL, deferred_interrupt
from auger_uq._base.status import STATUS_MEANINGS, Status
from auger_uq._base.values import in_range
from auger_uq.model.batch import BatchOptions, BatchResult, solve_batch
from auger_uq.model.params import DEFAULT_SOIL, SOIL_NAMES, SOILS, Geometry, InputError
from auger_uq.scenario.scene import (
    SENSIBLE,
    SOIL_RANGES,
    SceneError,
    resolve_drill,
    resolve_soil,
    sensible_text,
)

OPTIONAL_COLUMNS: tuple[str, ...] = (
    "soil", "rpm", "mu_s", "mu_0", "mu_2", "eta", "I_0", "rho", "n_band", "repose_deg", "psi",
    "gravity", "depth", "r_i", "r_o", "pitch",
)
"""Columns besides gamma: the options of ``auger-uq solve`` (psi is checked but, as in the
single solve, enters no result; repose_deg gives mu_s = tan(repose_deg) when mu_s is blank)."""
INPUT_COLUMNS: tuple[str, ...] = ("gamma", *OPTIONAL_COLUMNS)
USER_PREFIX = "x_"
"""A column whose name starts with this is the user's own: copied to the output unread."""
DRILL_COLUMNS: tuple[str, ...] = ("r_i", "r_o", "pitch")
"""Per-row drill [m]; a blank cell takes the paper's (:class:`auger_uq.model.params.Geometry`)."""
OUTPUT_COLUMNS: tuple[str, ...] = ("zeta", "zeta_steady", "status", "reason")
DEFAULT_DRILL: dict[str, float] = {name: getattr(Geometry(), name) for name in DRILL_COLUMNS}
DEFAULTS: dict[str, float] = {"rpm": 120.0, "gravity": 9.81, "depth": 1.0, **DEFAULT_DRILL}
"""A blank cell of these columns takes this value (the single solve's defaults)."""
_SOLVER_COLUMNS = ("rpm", "mu_s", "mu_0", "mu_2", "eta", "I_0", "rho", "n_band", "gravity",
                   "depth", "r_i", "r_o", "pitch")
"""Numeric columns handed to the batch solver (soil too; repose_deg, psi are not)."""


def _parse(text: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError, OverflowError):
        return math.nan
    return value if math.isfinite(value) else math.nan


def _range_of(col: str) -> tuple[object, str]:
    """(check, valid-range text) of a numeric column, the single solve's: the sensible
    range of a positive quantity (:data:`~auger_uq.scenario.scene.SENSIBLE`), else the
    soil's rule (repose_deg, psi)."""
    if col == "eta":  # its upper end is the drill's (checked by the batch solver)
        return (lambda v: v >= SENSIBLE["eta"][0] or v <= 0), sensible_text(col)
    if col in SENSIBLE:
        lo, hi, _ = SENSIBLE[col]
        return in_range(lo, hi), sensible_text(col)
    return SOIL_RANGES[col]


def nearest_column(name: str) -> str | None:
    """The valid column a misspelt name most likely means (case, ``_`` and ``-`` ignored)."""
    def norm(text: str) -> str:
        return text.lower().replace("_", "").replace("-", "").replace(" ", "")

    by_norm = {norm(c): c for c in INPUT_COLUMNS}
    if norm(name) in by_norm:
        return by_norm[norm(name)]
    close = difflib.get_close_matches(norm(name), list(by_norm), n=1, cutoff=0.6)
    return by_norm[close[0]] if close else None


def sniff_delimiter(first_line: str) -> str:
    """``;`` for a header with semicolons and no comma (a spreadsheet's export), else ``,``."""
    return ";" if ";" in first_line and "," not in first_line else ","


def read_table(in_path: str | Path) -> tuple[list[str], list[list[str]]]:
    """The header (names stripped of spaces) and the data rows of a CSV file.

    Blank lines are skipped; a row shorter than the header is padded with blank cells.
    The delimiter is :func:`sniff_delimiter`'s of the first line.

    Raises
    ------
    InputError
        ``--batch: FILE row R column C: ...``: unreadable file, not a regular file or
        above the size limit, no header, a column without a name, an unknown column, a
        duplicate name, a name of an output column, a row with more fields than the
        header, no data rows.
    """
    in_path = Path(in_path)
    header, rows, _ = _read_table(in_path)
    return header, rows


def _read_table(in_path: Path) -> tuple[list[str], list[list[str]], str]:
    """:func:`read_table`, and the delimiter it read the file with."""
    where = f"--batch: {in_path}"
    delimiter = ","
    try:
        with io.TextIOWrapper(open_input(in_path, where, CSV_MAX_BYTES), newline="",
                              encoding="utf-8-sig") as fh:
            delimiter = sniff_delimiter(fh.readline())
            fh.seek(0)
            reader = csv.reader(fh, delimiter=delimiter)
            header: list[str] | None = None
            rows: list[list[str]] = []
            for record in reader:
                if not record or (len(record) == 1 and not record[0].strip()):
                    continue  # a blank line
                if any("\0" in cell for cell in record):
                    raise InputError(f"{where} row {reader.line_num}: holds a NUL character "
                                     "(valid: text without NUL)")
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
    return header, rows, delimiter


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
        if name not in INPUT_COLUMNS and not name.startswith(USER_PREFIX):
            guess = nearest_column(name)
            hint = f"did you mean {guess}? " if guess else ""
            if ";" in name:
                hint += "a ';' in a name: separate the columns with ',' or only ';'; "
            raise InputError(f"{where} row 1 column {j}: unknown column {name!r}, it would be "
                             f"ignored ({hint}valid: {', '.join(INPUT_COLUMNS)}, or a column "
                             f"of your own named {USER_PREFIX}..., e.g. {USER_PREFIX}id)")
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
        ``soil`` (I or II, default II), ``rpm`` [rev/min], ``gravity`` [m/s^2],
        ``depth`` [m], ``mu_s``, ``mu_0``, ``mu_2``, ``I_0``, ``n_band`` [-], ``eta``
        [m], ``rho`` [kg/m^3], ``repose_deg`` [deg], ``psi`` [-] override the preset per
        row, ``r_i``, ``r_o``, ``pitch`` [m] the paper's drill (a blank cell: the
        single solve's default or the preset's value; a value outside the single
        solve's range, a bad drill or an eta outside (0, r_o - r_i): ``invalid_input``
        with its reason); columns named ``x_...`` are copied to the output unread.
    out_path : path
        Output CSV: the input columns plus ``zeta``, ``zeta_steady``, ``status``,
        ``reason``, with the input's delimiter; a regular file (replaced) or a new path.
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
        Unreadable or empty file, not a regular file or too large, no ``gamma``
        column, an unknown column, a header or row that would lose data
        (:func:`read_table`), an unwritable or unsafe output
        (:func:`check_output_csv`); nothing is solved then.
    KeyboardInterrupt
        Ctrl-C, raised between two compiled calls of at most
        :data:`~auger_uq._base.interrupt.MAX_SOLVES_PER_CALL` rows; nothing is written.
    """
    check_output_csv(out_path, in_path)
    in_path, out_path = Path(in_path), Path(out_path)
    header, records, delimiter = _read_table(in_path)
    rows = [dict(zip(header, r, strict=True)) for r in records]
    kw, reasons = _columns(header, rows)
    res = _solve_bounded(kw.pop("gamma"), friction, options, kw)
    invalid = int(Status.INVALID_INPUT)
    counts: dict[str, int] = {}
    out_rows = []
    for k, r in enumerate(rows):
        code = invalid if reasons[k] else int(res.status[k])
        if code == invalid and not reasons[k]:  # a rule across columns (mu_2 >= mu_s, eta)
            reasons[k] = _scene_reason({c: float(v[k]) for c, v in kw.items() if c != "soil"},
                                       str(kw["soil"][k]))
        st = STATUS_MEANINGS[code]
        counts[st] = counts.get(st, 0) + 1
        z, zs = (res.zeta[k], res.zeta_steady[k]) if code != invalid else (math.nan, math.nan)
        out_rows.append({**r,
                         "zeta": "" if not math.isfinite(z) else repr(float(z)),
                         "zeta_steady": "" if not math.isfinite(zs) else repr(float(zs)),
                         "status": st, "reason": reasons[k]})
    _write_atomic(out_path, header + list(OUTPUT_COLUMNS), out_rows, delimiter)
    return counts


def _columns(header: list[str], rows: list[dict[str, str]]
             ) -> tuple[dict[str, np.ndarray], list[str]]:
    """The batch solver's arrays of the rows (gamma, soil, numeric columns) and each row's
    reason to be ``invalid_input`` ('' if none): a cell that is not a finite number or is
    outside the single solve's range, an unknown soil, mu_s outside tan(repose_deg +- 1).

    A blank cell takes the single solve's default (:data:`DEFAULTS`) or the row's preset.
    """
    n = len(rows)
    numeric = [c for c in OPTIONAL_COLUMNS if c in header and c != "soil"]
    if "repose_deg" in numeric and "mu_s" not in numeric:
        numeric.append("mu_s")
    values = {c: np.empty(n) for c in numeric}
    gamma, soils, reasons = np.empty(n), np.empty(n, dtype=object), [""] * n
    for k, r in enumerate(rows):
        text = r["gamma"].strip()
        gamma[k] = _parse(text)
        reason = "" if math.isfinite(gamma[k]) else (
            f"gamma: not a finite number, got {text!r} (valid: a number > 1)")
        soils[k] = (r.get("soil") or "").strip() or DEFAULT_SOIL
        if soils[k] not in SOIL_NAMES and not reason:
            reason = f"soil must be one of {list(SOIL_NAMES)}, got {soils[k]!r}"
        preset = SOILS.get(soils[k], SOILS[DEFAULT_SOIL])
        for col in numeric:
            text = (r.get(col) or "").strip()
            if not text:
                values[col][k] = DEFAULTS[col] if col in DEFAULTS else getattr(
                    preset, col, math.nan)
                continue
            values[col][k] = value = _parse(text)
            ok, valid = _range_of(col)
            if not reason and not (math.isfinite(value) and ok(value)):
                reason = f"{col} must be {valid}, got {text!r}"
        if not reason and "repose_deg" in numeric and math.isfinite(values["repose_deg"][k]):
            reason = _repose(values, k, bool((r.get("mu_s") or "").strip()), soils[k])
        reasons[k] = reason
    kw: dict[str, np.ndarray] = {"gamma": np.where([bool(x) for x in reasons], np.nan, gamma),
                                 "soil": soils}
    kw.update({c: v for c, v in values.items() if c in _SOLVER_COLUMNS})
    return kw, reasons


def _repose(values: dict[str, np.ndarray], k: int, mu_s_given: bool, soil: str) -> str:
    """Row ``k``'s mu_s from its repose_deg (the single solve's rule); a reason or ''."""
    given = {"repose_deg": float(values["repose_deg"][k])}
    if mu_s_given:
        given["mu_s"] = float(values["mu_s"][k])
    try:
        user = resolve_soil(given, base=soil if soil in SOIL_NAMES else DEFAULT_SOIL)
    except SceneError as err:
        return str(err)
    values["mu_s"][k] = user.soil.mu_s
    return ""


def _scene_reason(values: dict[str, float], soil: str) -> str:
    """Why the batch solver refused a row whose cells are each in range: the single solve's
    message for its soil on its drill (:func:`~auger_uq.scenario.scene.resolve_soil`)."""
    try:
        geometry = resolve_drill({c: values[c] for c in DRILL_COLUMNS if c in values})
        resolve_soil({c: v for c, v in values.items() if c in SOIL_RANGES and c != "repose_deg"
                      and math.isfinite(v)}, base=soil if soil in SOIL_NAMES else DEFAULT_SOIL,
                     geometry=geometry, preset_key="soil")
    except SceneError as err:
        return str(err)
    return "refused by the batch solver (a value outside its domain)"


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


def _write_atomic(path: Path, columns: list[str], rows: list[dict], delimiter: str = ","
                  ) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=columns, delimiter=delimiter)
            w.writeheader()
            w.writerows(rows)

    try:
        check_target(path, "--out")  # still safe after the solve
        atomic_write(path, write)
    except OutputError as err:
        raise OutputError(f"--out: {str(err).removeprefix('--out: ')}") from None


__all__ = ["INPUT_COLUMNS", "OPTIONAL_COLUMNS", "OUTPUT_COLUMNS", "USER_PREFIX", "Status",
           "check_output_csv", "nearest_column", "read_table", "solve_csv"]
