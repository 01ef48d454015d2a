"""Study files: TOML in, frozen dataclasses out, every bad key named.

A study file has a ``[study]`` table (name, kind, title, seed) and the tables
its kind needs; see the README for the full schema. Unknown keys, wrong types
and out-of-range values raise :class:`StudyError` with a one-line message
``FILE: [table] key: problem (valid: ...)``.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .calibration.schema import (
    CALIBRATION_TABLES,
    NOISE_KEYS,
    check_calibration_tables,
    split_noise,
)
from .params import FRICTION_LAWS, SOIL_NAMES, InputError

StudyKind = Literal["uq", "sweep", "transients", "breakdown", "tradeoffs", "calibration"]
STUDY_KINDS: tuple[str, ...] = ("uq", "sweep", "transients", "breakdown", "tradeoffs",
                                "calibration")
UQ_INPUTS: tuple[str, ...] = ("mu_s", "mu_0", "eta", "I_0")
DOMAIN_TREATMENTS: tuple[str, ...] = ("complete_blocks",)


class StudyError(InputError):
    """A study file that cannot be run; the message names the file, the key and the valid range."""


@dataclass(frozen=True)
class ModelConfig:
    """[model]: the deterministic model every sample runs."""

    soil: str = "II"
    soils: tuple[str, ...] = ()
    """uq kind: run the study for each of these soils into one dataset (a ``soil`` dim)."""
    friction: str = "mu_i"
    gravity: float = 9.81
    rpm: float = 120.0
    depth: float = 1.0


@dataclass(frozen=True)
class SobolConfig:
    """[sobol]: Saltelli design size and bootstrap settings."""

    n_base: int = 256
    second_order: bool = True
    n_bootstrap: int = 200
    conf_level: float = 0.95
    keep_samples: bool = True
    target_st_conf: float = 0.0
    """Grow the design per gamma until every ST_conf is below this (0: no growth)."""
    n_base_max: int = 0
    """Largest base size the growth may reach (required with target_st_conf)."""


@dataclass(frozen=True)
class PCEConfig:
    """[pce]: polynomial chaos settings."""

    method: str = "regression"
    max_degree: int = 5
    n_samples: int = 0
    """Regression points (0: twice the number of terms at max_degree, a power of two)."""
    max_loo_error: float = 0.01
    """Indices of a PCE whose relative LOO error exceeds this are flagged unreliable."""


@dataclass(frozen=True)
class NoiseConfig:
    """[noise]: measurement noise on zeta."""

    sigma: float = 0.10
    form: str = "multiplicative"


@dataclass(frozen=True)
class StudyConfig:
    """A validated study file."""

    name: str
    kind: str
    title: str
    seed: int
    path: str
    text: str
    sha256: str
    model: ModelConfig = field(default_factory=ModelConfig)
    gamma: tuple[float, ...] = (2.0, 4.0, 8.0, 16.0, 32.0)
    inputs: tuple[str, ...] = UQ_INPUTS
    priors: Mapping[str, Any] = field(default_factory=dict)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    sobol: SobolConfig = field(default_factory=SobolConfig)
    pce: PCEConfig = field(default_factory=PCEConfig)
    domain_treatment: str = "complete_blocks"
    soils: tuple[str, ...] = ("I", "II")
    rpms: tuple[float, ...] = (80.0, 120.0, 160.0)
    gravities: tuple[float, ...] = (9.81, 3.71, 1.62)
    speeds_mm_per_min: tuple[float, ...] = (72.0, 144.0, 288.0)
    tolerances: tuple[float, ...] = (0.01, 0.10)
    accuracy: float = 1e-3
    quick: bool = False
    workers: int = 0
    scheduler: str = ""
    chunk_size: int = 64
    calibration: Mapping[str, Any] = field(default_factory=dict)
    """calibration kind: [data], [predict], [mcmc] and the [noise] estimate keys
    (:func:`auger_uq.calibration.schema.check_calibration_tables`)."""


_TABLES: dict[str, dict[str, tuple]] = {
    # table -> key -> (type, check, valid-range text)
    "study": {
        "name": (str, lambda v: v.isidentifier(), "an identifier"),
        "kind": (str, lambda v: v in STUDY_KINDS, f"one of {list(STUDY_KINDS)}"),
        "title": (str, lambda v: True, "a string"),
        "seed": (int, lambda v: v >= 0, "an integer >= 0"),
    },
    "model": {
        "soil": (str, lambda v: v in SOIL_NAMES, f"one of {list(SOIL_NAMES)}"),
        "soils": (list, lambda v: len(v) > 0 and all(x in SOIL_NAMES for x in v)
                  and len(set(v)) == len(v), f"a list of distinct names from {list(SOIL_NAMES)}"),
        "friction": (str, lambda v: v in FRICTION_LAWS, f"one of {list(FRICTION_LAWS)}"),
        "gravity": (float, lambda v: v > 0, "> 0 m/s^2"),
        "rpm": (float, lambda v: v > 0, "> 0 rev/min"),
        "depth": (float, lambda v: 0 < v <= 10, "in (0, 10] m"),
    },
    "gamma": {
        "values": (list, lambda v: len(v) > 0 and all(_num(x) and x > 1 for x in v),
                   "a non-empty list of numbers > 1"),
        "min": (float, lambda v: v > 1, "> 1"),
        "max": (float, lambda v: v > 1, "> 1"),
        "n": (int, lambda v: 2 <= v <= 1000, "an integer in [2, 1000]"),
        "spacing": (str, lambda v: v in ("log", "linear"), "one of ['log', 'linear']"),
    },
    "inputs": {
        "names": (list, lambda v: len(v) > 0 and all(x in UQ_INPUTS for x in v)
                  and len(set(v)) == len(v), f"a list of distinct names from {list(UQ_INPUTS)}"),
    },
    "priors": {},  # one sub-table per input, checked by the UQ engine's from_dict
    "noise": {
        "sigma": (float, lambda v: 0 <= v <= 1, "in [0, 1]"),
        "form": (str, lambda v: v in ("multiplicative", "additive"),
                 "one of ['multiplicative', 'additive']"),
    },
    "sobol": {
        "n_base": (int, lambda v: v >= 2 and (v & (v - 1)) == 0 and v <= 2**22,
                   "a power of two in [2, 2^22]"),
        "second_order": (bool, lambda v: True, "true or false"),
        "n_bootstrap": (int, lambda v: 10 <= v <= 10000, "an integer in [10, 10000]"),
        "conf_level": (float, lambda v: 0 < v < 1, "in (0, 1)"),
        "keep_samples": (bool, lambda v: True, "true or false"),
        "target_st_conf": (float, lambda v: 0 < v < 1, "in (0, 1)"),
        "n_base_max": (int, lambda v: v >= 2 and (v & (v - 1)) == 0 and v <= 2**22,
                       "a power of two in [2, 2^22]"),
    },
    "pce": {
        "method": (str, lambda v: v in ("regression", "projection"),
                   "one of ['regression', 'projection']"),
        "max_degree": (int, lambda v: 1 <= v <= 12, "an integer in [1, 12]"),
        "n_samples": (int, lambda v: v >= 0, "an integer >= 0"),
        "max_loo_error": (float, lambda v: 0 < v < 1, "in (0, 1)"),
    },
    "domain": {
        "treatment": (str, lambda v: v in DOMAIN_TREATMENTS, f"one of {list(DOMAIN_TREATMENTS)}"),
    },
    "sweep": {
        "soils": (list, lambda v: len(v) > 0 and all(x in SOIL_NAMES for x in v),
                  f"a list from {list(SOIL_NAMES)}"),
        "rpms": (list, lambda v: len(v) > 0 and all(_num(x) and x > 0 for x in v),
                 "a list of numbers > 0"),
        "gravities": (list, lambda v: len(v) > 0 and all(_num(x) and x > 0 for x in v),
                      "a list of numbers > 0 (m/s^2)"),
        "tolerances": (list, lambda v: len(v) > 0 and all(_num(x) and 0 < x < 1 for x in v),
                       "a list of numbers in (0, 1)"),
    },
    "transients": {
        "speeds_mm_per_min": (list, lambda v: len(v) > 0 and all(_num(x) and x > 0 for x in v),
                              "a list of numbers > 0 (mm/min)"),
    },
    "tradeoffs": {
        "accuracy": (float, lambda v: 0 < v < 1, "in (0, 1)"),
        "quick": (bool, lambda v: True, "true or false"),
    },
    "run": {
        "workers": (int, lambda v: 0 <= v <= 256, "an integer in [0, 256]"),
        "scheduler": (str, lambda v: True, "a scheduler address such as tcp://host:8786"),
        "chunk_size": (int, lambda v: 1 <= v <= 100000, "an integer in [1, 100000]"),
    },
}
_TABLES.update(CALIBRATION_TABLES)  # calibration kind: [data], [predict], [mcmc]
_TABLES["noise"] = {**_TABLES["noise"], **NOISE_KEYS}


def _num(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _check(path: str, table: str, data: Mapping[str, Any]) -> dict[str, Any]:
    schema = _TABLES[table]
    if not isinstance(data, Mapping):
        raise StudyError(f"{path}: [{table}] must be a table")
    out: dict[str, Any] = {}
    for key, value in data.items():
        if table == "priors":
            out[key] = value
            continue
        if key not in schema:
            raise StudyError(f"{path}: [{table}] {key}: unknown key (valid: {', '.join(schema)})")
        typ, ok, valid = schema[key]
        if typ is float and _num(value):
            value = float(value)
        good_type = (isinstance(value, typ) and not (typ is int and isinstance(value, bool))
                     and (typ is not float or math.isfinite(value)))
        if not good_type or not ok(value):
            raise StudyError(f"{path}: [{table}] {key}: must be {valid}, got {value!r}")
        out[key] = value
    return out


def load_study(path: str | Path) -> StudyConfig:
    """Read and validate a study file.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    StudyConfig

    Raises
    ------
    StudyError
        Missing or unreadable file, malformed TOML, unknown tables or keys, wrong
        types, out-of-range or inconsistent values.
    """
    path = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise StudyError(f"{path}: study file not found") from None
    except OSError as err:
        raise StudyError(f"{path}: cannot read study file ({err.strerror})") from None
    try:
        text = raw.decode("utf-8")
        data = tomllib.loads(text)
    except UnicodeDecodeError:
        raise StudyError(f"{path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"{path}: malformed TOML ({err})") from None
    return parse_study(data, path=path, text=text)


def parse_study(data: Mapping[str, Any], *, path: str = "<study>", text: str = "") -> StudyConfig:
    """Validate a parsed study mapping (see :func:`load_study`)."""
    for table in data:
        if table not in _TABLES:
            raise StudyError(f"{path}: [{table}]: unknown table (valid: {', '.join(_TABLES)})")
    t = {name: _check(path, name, data.get(name, {})) for name in _TABLES}
    study = t["study"]
    for key in ("name", "kind"):
        if key not in study:
            raise StudyError(f"{path}: [study] {key}: missing (required: name, kind)")
    kw: dict[str, Any] = {
        "name": study["name"], "kind": study["kind"], "title": study.get("title", study["name"]),
        "seed": study.get("seed", 0), "path": path, "text": text,
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
        "model": ModelConfig(**{k: (tuple(v) if k == "soils" else v)
                                for k, v in t["model"].items()}),
        "noise": _make(NoiseConfig, split_noise(t["noise"])[0]),
        "sobol": _sobol_config(path, t["sobol"]),
        "pce": _make(PCEConfig, t["pce"]),
        "priors": dict(t["priors"]),
    }
    kw["gamma"] = _gamma_grid(path, t["gamma"])
    if "names" in t["inputs"]:
        kw["inputs"] = tuple(t["inputs"]["names"])
    for key in t["priors"]:
        if key not in kw.get("inputs", UQ_INPUTS):
            raise StudyError(f"{path}: [priors] {key}: not an uncertain input of this study "
                             f"(valid: {', '.join(kw.get('inputs', UQ_INPUTS))})")
    if "treatment" in t["domain"]:
        kw["domain_treatment"] = t["domain"]["treatment"]
    sweep = t["sweep"]
    for key in ("soils", "rpms", "gravities", "tolerances"):
        if key in sweep:
            conv = str if key == "soils" else float
            kw[key] = tuple(conv(x) for x in sweep[key])
    if "speeds_mm_per_min" in t["transients"]:
        kw["speeds_mm_per_min"] = tuple(float(x) for x in t["transients"]["speeds_mm_per_min"])
    kw.update(t["run"])
    kw.update(t["tradeoffs"])
    try:
        kw["calibration"] = check_calibration_tables(path, study["kind"], {
            **{k: t[k] for k in ("data", "predict", "mcmc")}, "noise": split_noise(t["noise"])[1]})
    except ValueError as err:
        raise StudyError(str(err)) from None
    return StudyConfig(**kw)


def _make(cls, table: Mapping[str, Any]):
    return cls(**table)


def _sobol_config(path: str, table: Mapping[str, Any]) -> SobolConfig:
    sobol = SobolConfig(**table)
    if ("target_st_conf" in table) != ("n_base_max" in table):
        given, other = (("target_st_conf", "n_base_max") if "target_st_conf" in table
                        else ("n_base_max", "target_st_conf"))
        raise StudyError(f"{path}: [sobol] {other}: required with {given}")
    if sobol.n_base_max and sobol.n_base_max < sobol.n_base:
        raise StudyError(f"{path}: [sobol] n_base_max: must be a power of two >= n_base = "
                         f"{sobol.n_base}, got {sobol.n_base_max}")
    return sobol


def _gamma_grid(path: str, table: Mapping[str, Any]) -> tuple[float, ...]:
    if not table:
        return StudyConfig.__dataclass_fields__["gamma"].default
    if "values" in table:
        extra = set(table) - {"values"}
        if extra:
            raise StudyError(f"{path}: [gamma] {sorted(extra)[0]}: not allowed with 'values'")
        return tuple(sorted(float(x) for x in table["values"]))
    for key in ("min", "max", "n"):
        if key not in table:
            raise StudyError(f"{path}: [gamma] {key}: missing (give 'values', or min, max, n)")
    lo, hi, n = table["min"], table["max"], table["n"]
    if not hi > lo:
        raise StudyError(f"{path}: [gamma] max: must be > min = {lo:g}, got {hi:g}")
    if table.get("spacing", "log") == "log":
        r = [lo * (hi / lo) ** (i / (n - 1)) for i in range(n)]
    else:
        r = [lo + (hi - lo) * i / (n - 1) for i in range(n)]
    return tuple(float(f"{x:.6g}") for x in r)
