"""Study files: TOML in, frozen dataclasses out, every bad key named.

A study file has a ``[study]`` table (name, kind, title, seed) and the tables
its kind needs; see the README for the full schema. :func:`load_study` returns the
kind's spec type (:data:`SPEC_TYPES`: :class:`UQSpec`, :class:`SweepSpec`, ...), which
holds only what its kind reads; the tables a kind reads (:data:`KIND_TABLES`) are those
its spec type's fields come from. Unknown keys, wrong types
and out-of-range values raise :class:`StudyError` with a one-line message
``FILE: [table] key: problem (valid: ...)``.
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from auger_uq._base.errors import StudyError
from auger_uq._base.inputs import STUDY_MAX_BYTES, read_input
from auger_uq._base.values import in_range as _in
from auger_uq._base.values import is_number as _num
from auger_uq._base.values import is_subnormal as _subnormal
from auger_uq.calibration.schema import (
    CALIBRATION_KIND,
    CALIBRATION_TABLES,
    NOISE_KEYS,
    check_calibration_tables,
    split_noise,
)
from auger_uq.model.params import FRICTION_LAWS, SOIL_NAMES, Geometry, InputError, Soil, soil_preset
from auger_uq.scenario.priors import DEFAULT_PRIOR_INPUTS, PRIOR_KINDS_TEXT
from auger_uq.scenario.scene import (
    DRILL_RANGES,
    SENSIBLE,
    SOIL_RANGES,
    SceneError,
    resolve_drill,
    resolve_soil,
    sensible_text,
)
from auger_uq.spec import kinds as registry
from auger_uq.spec.plan import PlanConfig, check_plan_tables
from auger_uq.uq.pce import PCESettings
from auger_uq.uq.settings import IndexSettings

UQ_INPUTS: tuple[str, ...] = DEFAULT_PRIOR_INPUTS
"""The default [inputs] names: the inputs with a default prior."""
INPUT_NAMES: tuple[str, ...] = (*UQ_INPUTS, "rho", "mu_2", "n_band", "r_i", "r_o", "pitch")
"""Every model parameter [inputs] names may hold (the others need a [priors.NAME] table)."""
_SCENE_TABLES = ("soil", "drill")
SCENE_REFUSED: dict[str, str] = {
    "tradeoffs": "it measures the solvers' speed and accuracy on the paper's two soils and "
                 "drill (a benchmark of the solvers, not a study of a scene)",
}
"""Study kinds that take no [soil] or [drill] table, and why."""
DOMAIN_TREATMENTS: tuple[str, ...] = ("truncate",)
"""The only target: the prior conditioned on the model's domain (docs/model.md)."""


SEED_MAX = 2**63 - 1
"""Largest seed (stored as a 64-bit netCDF attribute)."""
GRAVITY_RANGE = (0.1, 100.0)
"""Gravity [m/s^2] the batch solver is checked over (Ceres 0.28, Moon 1.62, Jupiter 24.8)."""
RPM_RANGE = (1.0, 1000.0)
"""Rotation rate [rev/min] the batch solver is checked over."""
DEPTH_RANGE = (0.1, 10.0)
"""Target depth [m]: below 0.1 m the start transient dominates (zeta < 0 or > 1 seen at 1 um)."""
NAME_MAX = 100
"""Longest study name in characters."""
NAME_MAX_BYTES = 200
"""Longest study name in UTF-8 bytes, as file systems count a name (255 bytes per path
component): ``.NAME.PID.RANDOM.publishing`` stays within it."""
TARGET_HALF_WIDTH_MIN = 1e-6
"""Smallest [sobol] target_half_width: the replicates it asks for grow as its inverse square."""
SPEED_RANGE = (1e-3, 1e5)
"""Penetration speeds [mm/min] of [transients] (1e-320 overflowed the speed ratio)."""
SCHEDULER_SCHEMES = ("tcp", "tls")

_SCHEDULER = re.compile(r"^(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+)"
                        r":(?P<port>[0-9]{1,5})/?$")


def check_scheduler_address(address: object, where: str) -> tuple[str, str, int]:
    """Split a scheduler address ``[tcp://]HOST:PORT`` (or ``tls://``) into its parts.

    Raises
    ------
    StudyError
        ``where: missing port number (valid: [tcp://]HOST:PORT or tls://HOST:PORT,
        e.g. tcp://10.0.0.5:8786), got 'garbage'`` (or: unknown address scheme, ...).
    """
    valid = "valid: [tcp://]HOST:PORT or tls://HOST:PORT, e.g. tcp://10.0.0.5:8786"
    text = address if isinstance(address, str) else ""
    m = _SCHEDULER.match(text)
    scheme = text.split("://", 1)[0] if "://" in text else "tcp"
    if not text.strip():
        problem = "must be a dask.distributed scheduler address"
    elif scheme not in SCHEDULER_SCHEMES:
        problem = f"unknown address scheme {scheme!r}"
    elif not re.search(r":[0-9]+/?$", text.split("://", 1)[-1]):
        problem = "missing port number"
    elif not m or not 1 <= int(m.group("port")) <= 65535:
        problem = "not a scheduler address"
    else:
        return scheme, m.group("host").strip("[]"), int(m.group("port"))
    raise StudyError(f"{where}: {problem} ({valid}), got {_short(address)}")


def _short(value: object, width: int = 60) -> str:
    """``repr(value)``, cut to ``width`` characters (a 400-digit number stays one short line)."""
    text = repr(value)
    return text if len(text) <= width else f"{text[:width - 20]}...{text[-12:]}"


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


PCE_COORDINATES: tuple[str, ...] = ("inputs", "steady_slope")
"""The values of [pce] coordinates."""


@dataclass(frozen=True)
class PCEConfig:
    """[pce]: polynomial chaos settings, as the study file writes them.

    :meth:`settings` is the one conversion to the engine's
    :class:`~auger_uq.uq.pce.PCESettings`, whose checks are the rules (the study file
    adds only its own cap on ``max_degree``).
    """

    method: str = PCESettings.method
    max_degree: int = 5
    """Candidate total degrees 1..max_degree; the LOO error picks one per output."""
    n_samples: int = 0
    """Regression points (0: twice the number of terms at max_degree, a power of two)."""
    max_loo_error: float = PCESettings.max_loo_error
    """Indices of a PCE whose relative LOO error exceeds this are flagged unreliable."""
    max_samples: int = 0
    """Cap of the regression design when [sobol] target_half_width grows it (0: no growth)."""
    coordinates: str = "inputs"
    """The surrogate's coordinates: "inputs", or "steady_slope" (mu_0 replaced by the
    steady line's slope, :class:`~auger_uq.scenario.zeta_model.SteadySlopeCoordinates`)."""

    def settings(self) -> PCESettings:
        """The engine's settings (raises ValueError naming the field it refuses)."""
        return PCESettings(method=self.method, degrees=tuple(range(1, self.max_degree + 1)),
                           n_samples=self.n_samples or None, max_loo_error=self.max_loo_error,
                           max_samples=self.max_samples or None)


@dataclass(frozen=True)
class NoiseConfig:
    """[noise]: measurement noise on zeta."""

    sigma: float = 0.10
    form: str = "multiplicative"


DEFAULT_GAMMA: tuple[float, ...] = (2.0, 4.0, 8.0, 16.0, 32.0)
"""The [gamma] grid of a study file without one."""


def _from(*tables: str) -> dict[str, tuple[str, ...]]:
    """Field metadata: the study-file tables a spec field is read from."""
    return {"tables": tables}


@dataclass(frozen=True)
class StudySpec:
    """What every study has: its [study] table, the file it came from and its [run] table.

    :func:`parse_study` returns the subclass of the study's kind (:data:`SPEC_TYPES`),
    which holds only what that kind reads; each field's ``metadata["tables"]`` names the
    tables it comes from (:func:`spec_tables`, the source of :data:`KIND_TABLES`).
    """

    name: str = field(metadata=_from("study"))
    kind: str = field(metadata=_from("study"))
    title: str = field(metadata=_from("study"))
    seed: int = field(metadata=_from("study"))
    path: str
    text: str
    sha256: str
    workers: int = field(default=0, metadata=_from("run"))
    scheduler: str = field(default="", metadata=_from("run"))
    chunk_size: int = field(default=64, metadata=_from("run"))


StudyConfig = StudySpec
"""A validated study of any kind (the base of the kinds' spec types)."""


@dataclass(frozen=True)
class SceneSpec(StudySpec):
    """A study that runs the model on a scene: [model], [soil] and [drill].

    Every kind but ``tradeoffs``, which benchmarks the solvers on the paper's fixed
    soils and drill and reads none of these tables (:data:`SCENE_REFUSED`).
    """

    model: ModelConfig = field(default_factory=ModelConfig, metadata=_from("model"))
    user_soil: Soil | None = field(default=None, metadata=_from("soil"))
    """The [soil] table resolved and validated (None: the [model] soil preset)."""
    repose_deg: float = field(default=math.nan, metadata=_from("soil"))
    """Angle of repose of the user soil [deg] (its mu_s prior), NaN without [soil]."""
    soil_base: str = field(default="", metadata=_from("soil"))
    """The preset the [soil] table starts from ("" for none)."""
    geometry: Geometry = field(default_factory=Geometry, metadata=_from("drill"))
    """The [drill] table (default: the paper's drill)."""

    def preset_soils(self) -> tuple[str, ...]:
        """The preset soils the study solves when it has no [soil] table.

        Returns
        -------
        tuple of str
            Here the [model] soil; the kinds that read other soils override this.
        """
        return (self.model.soil,)


@dataclass(frozen=True)
class InputsSpec(SceneSpec):
    """A study with uncertain inputs: [inputs] and [priors] (uq, breakdown, calibration)."""

    inputs: tuple[str, ...] = field(default=UQ_INPUTS, metadata=_from("inputs"))
    priors: Mapping[str, Any] = field(default_factory=dict, metadata=_from("priors"))


@dataclass(frozen=True)
class UQSpec(InputsSpec):
    """A ``uq`` study: Sobol' indices and PCE per gamma (and per [model] soils)."""

    gamma: tuple[float, ...] = field(default=DEFAULT_GAMMA, metadata=_from("gamma"))
    noise: NoiseConfig = field(default_factory=NoiseConfig, metadata=_from("noise"))
    sobol: IndexSettings = field(default_factory=IndexSettings, metadata=_from("sobol"))
    keep_samples: bool = field(default=True, metadata=_from("sobol"))
    """[sobol] keep_samples: store the Saltelli design and its zeta in the dataset."""
    pce: PCEConfig = field(default_factory=PCEConfig, metadata=_from("pce"))
    domain_treatment: str = field(default="truncate", metadata=_from("domain"))

    def preset_soils(self) -> tuple[str, ...]:
        """[model] soils, else the [model] soil."""
        return self.model.soils or (self.model.soil,)


DEFAULT_SWEEP_SOILS: tuple[str, ...] = ("I", "II")
"""[sweep] soils of a study file without it."""


@dataclass(frozen=True)
class SweepSpec(SceneSpec):
    """A ``sweep`` study: zeta(gamma) for soils x rotation rates."""

    gamma: tuple[float, ...] = field(default=DEFAULT_GAMMA, metadata=_from("gamma"))
    noise: NoiseConfig = field(default_factory=NoiseConfig, metadata=_from("noise"))
    soils: tuple[str, ...] = field(default=DEFAULT_SWEEP_SOILS, metadata=_from("sweep"))
    rpms: tuple[float, ...] = field(default=(80.0, 120.0, 160.0), metadata=_from("sweep"))

    def preset_soils(self) -> tuple[str, ...]:
        """The [sweep] soils."""
        return self.soils


@dataclass(frozen=True)
class TransientsSpec(SceneSpec):
    """A ``transients`` study: depth profiles at several speeds and zeta against gamma."""

    gamma: tuple[float, ...] = field(default=DEFAULT_GAMMA, metadata=_from("gamma"))
    noise: NoiseConfig = field(default_factory=NoiseConfig, metadata=_from("noise"))
    soils: tuple[str, ...] = field(default=DEFAULT_SWEEP_SOILS, metadata=_from("sweep"))
    speeds_mm_per_min: tuple[float, ...] = field(default=(72.0, 144.0, 288.0),
                                                 metadata=_from("transients"))

    def preset_soils(self) -> tuple[str, ...]:
        """The [model] soil (the profiles) and the [sweep] soils (zeta against gamma)."""
        return tuple(dict.fromkeys((self.model.soil, *self.soils)))


@dataclass(frozen=True)
class BreakdownSpec(InputsSpec):
    """A ``breakdown`` study: where the steady line stops describing the drill."""

    gamma: tuple[float, ...] = field(default=DEFAULT_GAMMA, metadata=_from("gamma"))
    sobol: IndexSettings = field(default_factory=IndexSettings, metadata=_from("sobol"))
    domain_treatment: str = field(default="truncate", metadata=_from("domain"))
    soils: tuple[str, ...] = field(default=DEFAULT_SWEEP_SOILS, metadata=_from("sweep"))
    gravities: tuple[float, ...] = field(default=(9.81, 3.71, 1.62), metadata=_from("sweep"))
    tolerances: tuple[float, ...] = field(default=(0.01, 0.10), metadata=_from("sweep"))

    def preset_soils(self) -> tuple[str, ...]:
        """The [sweep] soils."""
        return self.soils


@dataclass(frozen=True)
class TradeoffsSpec(StudySpec):
    """A ``tradeoffs`` study: the solvers' speed and accuracy (no scene, no [model])."""

    accuracy: float = field(default=1e-3, metadata=_from("tradeoffs"))
    quick: bool = field(default=False, metadata=_from("tradeoffs"))


@dataclass(frozen=True)
class CalibrationSpec(InputsSpec):
    """A ``calibration`` study: the posterior of the inputs from measured zeta."""

    noise: NoiseConfig = field(default_factory=NoiseConfig, metadata=_from("noise"))
    calibration: Mapping[str, Any] = field(default_factory=dict,
                                           metadata=_from("data", "predict", "mcmc", "noise"))
    """[data], [predict], [mcmc] and the [noise] estimate keys
    (:func:`auger_uq.calibration.schema.check_calibration_tables`)."""


@dataclass(frozen=True)
class PlanSpec(InputsSpec):
    """A ``plan`` study: the drive that collects enough sample with a stated confidence."""

    plan: PlanConfig = field(default_factory=PlanConfig, metadata=_from("plan", "posterior"))
    """[plan] and [posterior] (:func:`auger_uq.spec.plan.check_plan_tables`)."""


SHARED_TABLES_FIRST: tuple[str, ...] = (
    "study", "model", "gamma", "inputs", "priors", "noise", "sobol", "pce", "domain", "sweep")
SHARED_TABLES_LAST: tuple[str, ...] = (*_SCENE_TABLES, "run")
"""The tables every kind may read come first and last; a kind's own tables (its
:attr:`~auger_uq.spec.kinds.Kind.tables`) between them, in registration order."""


def spec_types() -> dict[str, type[StudySpec]]:
    """The spec type :func:`parse_study` returns for each registered study kind."""
    return {name: kind.spec_type() for name, kind in registry.kinds().items()}


def table_schemas() -> dict[str, dict[str, tuple]]:
    """Every study-file table's schema (``key -> (type, check, valid text)``), in
    :data:`TABLE_ORDER`: the shared tables and the registered kinds' own."""
    out = {t: dict(_SHARED[t]) for t in SHARED_TABLES_FIRST}
    names = registry.names()
    out["study"]["kind"] = (str, lambda v: v in names, f"one of {list(names)}")
    for kind in registry.kinds().values():
        for table, keys in kind.table_schemas().items():
            out[table] = {**out.get(table, {}), **keys}
    out.update({t: dict(_SHARED[t]) for t in SHARED_TABLES_LAST})
    return out


def _extension_keys() -> dict[tuple[str, str], str]:
    """(shared table, key) -> the kind that added the key (e.g. [noise] estimate)."""
    return {(table, key): kind.name for kind in registry.kinds().values()
            for table, keys in kind.table_schemas().items() if table in _SHARED
            for key in keys}


def spec_tables(spec_type: type[StudySpec]) -> tuple[str, ...]:
    """The study-file tables a spec type's fields are read from.

    Parameters
    ----------
    spec_type : type
        :class:`StudySpec` or a subclass.

    Returns
    -------
    tuple of str
        The tables named by the fields' ``metadata["tables"]``, in :data:`TABLE_ORDER`.
    """
    read = {t for f in fields(spec_type) for t in f.metadata.get("tables", ())}
    return tuple(t for t in table_schemas() if t in read)


def __getattr__(name: str) -> Any:
    """The registry's views, computed when read (a kind registered later is in them):
    ``STUDY_KINDS``, ``SPEC_TYPES``, ``TABLE_ORDER``, ``KIND_TABLES`` and ``_TABLES``."""
    if name == "STUDY_KINDS":  # the registered kinds' names
        return registry.names()
    if name == "SPEC_TYPES":
        return spec_types()
    if name == "TABLE_ORDER":  # every table, in the order the messages list them
        return tuple(table_schemas())
    if name == "KIND_TABLES":  # the tables each kind reads; any other is refused
        return {kind: spec_tables(cls) for kind, cls in spec_types().items()}
    if name == "_TABLES":
        return table_schemas()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_SHARED: dict[str, dict[str, tuple]] = {
    # table -> key -> (type, check, valid-range text); "kind" is set by table_schemas
    # from the registry
    "study": {
        "name": (str, lambda v: v.isidentifier() and len(v) <= NAME_MAX
                 and len(v.encode("utf-8", "surrogatepass")) <= NAME_MAX_BYTES,
                 f"an identifier of at most {NAME_MAX} characters and {NAME_MAX_BYTES} "
                 "bytes in UTF-8"),
        "kind": (str, lambda v: False, "a registered kind"),  # see table_schemas
        "title": (str, lambda v: True, "a string"),
        "seed": (int, lambda v: 0 <= v <= SEED_MAX, "an integer in [0, 2^63 - 1]"),
    },
    "model": {
        "soil": (str, lambda v: v in SOIL_NAMES, f"one of {list(SOIL_NAMES)}"),
        "soils": (list, lambda v: len(v) > 0 and all(x in SOIL_NAMES for x in v)
                  and len(set(v)) == len(v), f"a list of distinct names from {list(SOIL_NAMES)}"),
        "friction": (str, lambda v: v in FRICTION_LAWS, f"one of {list(FRICTION_LAWS)}"),
        "gravity": (float, _in(*GRAVITY_RANGE), "in [0.1, 100] m/s^2"),
        "rpm": (float, _in(*RPM_RANGE), "in [1, 1000] rev/min"),
        "depth": (float, _in(*DEPTH_RANGE), "in [0.1, 10] m"),
    },
    "gamma": {
        "values": (list, lambda v: len(v) > 0 and all(_num(x) and x > 1 for x in v)
                   and len({float(x) for x in v}) == len(v),
                   "a non-empty list of distinct numbers > 1"),
        "min": (float, lambda v: v > 1, "> 1"),
        "max": (float, lambda v: v > 1, "> 1"),
        "n": (int, lambda v: 2 <= v <= 1000, "an integer in [2, 1000]"),
        "spacing": (str, lambda v: v in ("log", "linear"), "one of ['log', 'linear']"),
    },
    "inputs": {
        "names": (list, lambda v: len(v) > 0 and all(x in INPUT_NAMES for x in v)
                  and len(set(v)) == len(v),
                  f"a list of distinct names from {list(INPUT_NAMES)} (all but the first four "
                  "need a [priors.NAME] table)"),
    },
    "priors": {},  # one sub-table per input, checked by the UQ engine's from_dict
    "noise": {
        "sigma": (float, lambda v: 0 <= v <= 1, "in [0, 1]"),
        "form": (str, lambda v: v in ("multiplicative", "additive"),
                 "one of ['multiplicative', 'additive']"),
    },
    "sobol": {
        "n_base": (int, lambda v: v >= 2 and (v & (v - 1)) == 0 and v <= 2**16,
                   "a power of two in [2, 2^16] (base samples per replicate)"),
        "replicates": (int, lambda v: 10 <= v <= 1000, "an integer in [10, 1000]"),
        "target_half_width": (float, lambda v: TARGET_HALF_WIDTH_MIN <= v < 1,
                              f"in [{TARGET_HALF_WIDTH_MIN:g}, 1) (smaller targets overflow "
                              "the replicate count they ask for)"),
        "max_replicates": (int, lambda v: 10 <= v <= 10000, "an integer in [10, 10000]"),
        "conf_level": (float, lambda v: 0 < v < 1, "in (0, 1)"),
        "keep_samples": (bool, lambda v: True, "true or false"),
        "surrogate_n_base": (int, lambda v: 64 <= v <= 2**16 and (v & (v - 1)) == 0,
                             "a power of two in [64, 2^16] (base samples per surrogate "
                             "replicate)"),
        "surrogate_replicates": (int, lambda v: 10 <= v <= 1000, "an integer in [10, 1000]"),
        "max_surrogate_replicates": (int, lambda v: 10 <= v <= 10000,
                                     "an integer in [10, 10000]"),
    },
    "pce": {  # types here; the ranges are PCESettings' (see _pce_config)
        "method": (str, lambda v: True, "a string"),
        "max_degree": (int, lambda v: 1 <= v <= 12, "an integer in [1, 12]"),
        "n_samples": (int, lambda v: True, "an integer"),
        "max_loo_error": (float, lambda v: True, "a number"),
        "max_samples": (int, lambda v: True, "an integer"),
        "coordinates": (str, lambda v: v in PCE_COORDINATES,
                        f"one of {list(PCE_COORDINATES)}"),
    },
    "domain": {
        "treatment": (str, lambda v: v in DOMAIN_TREATMENTS,
                      f"one of {list(DOMAIN_TREATMENTS)} (complete_blocks was removed: it "
                      "estimated no quantity of the model and the prior alone)"),
    },
    "sweep": {
        "soils": (list, lambda v: len(v) > 0 and all(x in SOIL_NAMES for x in v)
                  and len(set(v)) == len(v), f"a list of distinct names from {list(SOIL_NAMES)}"),
        "rpms": (list, lambda v: len(v) > 0 and all(_num(x) and _in(*RPM_RANGE)(x) for x in v)
                 and len({float(x) for x in v}) == len(v),
                 "a list of distinct numbers in [1, 1000] (rev/min)"),
        "gravities": (list, lambda v: len(v) > 0 and all(_num(x) and _in(*GRAVITY_RANGE)(x)
                                                          for x in v)
                      and len({float(x) for x in v}) == len(v),
                      "a list of distinct numbers in [0.1, 100] (m/s^2)"),
        "tolerances": (list, lambda v: len(v) > 0 and all(_num(x) and 0 < x < 1 for x in v)
                       and len({float(x) for x in v}) == len(v),
                       "a list of distinct numbers in (0, 1)"),
    },
    "soil": {
        "base": (str, lambda v: v in SOIL_NAMES, f"one of {list(SOIL_NAMES)}"),
        **{key: (float, ok, valid) for key, (ok, valid) in SOIL_RANGES.items()},
    },
    "drill": {key: (float, ok, valid) for key, (ok, valid) in DRILL_RANGES.items()},
    "run": {
        "workers": (int, lambda v: 0 <= v <= 256, "an integer in [0, 256]"),
        "scheduler": (str, lambda v: _scheduler_ok(v),
                      "a dask.distributed scheduler address [tcp://]HOST:PORT or "
                      "tls://HOST:PORT, e.g. tcp://10.0.0.5:8786"),
        "chunk_size": (int, lambda v: 1 <= v <= 100000, "an integer in [1, 100000]"),
    },
}
TRANSIENTS_TABLES: dict[str, dict[str, tuple]] = {
    "transients": {
        "speeds_mm_per_min": (list, lambda v: len(v) > 0
                              and all(_num(x) and _in(*SPEED_RANGE)(x) for x in v)
                              and len({float(x) for x in v}) == len(v),
                              f"a list of distinct numbers in [{SPEED_RANGE[0]:g}, "
                              f"{SPEED_RANGE[1]:g}] (mm/min)"),
    },
}
"""The ``transients`` kind's table."""
TRADEOFFS_TABLES: dict[str, dict[str, tuple]] = {
    "tradeoffs": {
        "accuracy": (float, lambda v: 0 < v < 1, "in (0, 1)"),
        "quick": (bool, lambda v: True, "true or false"),
    },
}
"""The ``tradeoffs`` kind's table."""
CALIBRATION_KIND_TABLES: dict[str, dict[str, tuple]] = {**CALIBRATION_TABLES, "noise": NOISE_KEYS}
"""The ``calibration`` kind's tables ([data], [predict], [mcmc]) and its [noise] keys."""


def _scheduler_ok(v: str) -> bool:
    try:
        check_scheduler_address(v, "")
    except StudyError:
        return False
    return True


def _check(path: str, table: str, data: Mapping[str, Any],
           schema: Mapping[str, tuple]) -> dict[str, Any]:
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
        if typ is str and good_type and "\x00" in value:
            raise StudyError(f"{path}: [{table}] {key}: must be {valid} without NUL "
                             "characters (netCDF cannot store them)")
        if typ is float and good_type and _subnormal(value):
            if table in _SCENE_TABLES and key in SENSIBLE:
                valid = sensible_text(key)
            raise StudyError(f"{path}: [{table}] {key}: must be {valid}, got {_short(value)} "
                             "(a subnormal number, below 2.2e-308)")
        if not good_type or not ok(value):
            raise StudyError(f"{path}: [{table}] {key}: must be {valid}, got {_short(value)}")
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
    StudySpec
        An instance of the kind's spec type (:data:`SPEC_TYPES`).

    Raises
    ------
    StudyError
        Missing or unreadable file, not a regular file (a FIFO, a device), larger than
        :data:`~auger_uq._base.inputs.STUDY_MAX_BYTES`, a NUL byte, malformed TOML,
        unknown tables or keys, wrong types, out-of-range or inconsistent values.
    """
    path = str(path)
    try:  # a regular file of at most 1 MiB, without NUL bytes, read once
        raw = read_input(path, f"{path}: cannot read study file:", STUDY_MAX_BYTES,
                         refuse_nul=False)
    except InputError as err:
        message = str(err).replace("cannot read study file:: file not found",
                                   "study file not found")
        raise StudyError(message.replace("study file:: ", "study file: ")) from None
    try:
        text = raw.decode("utf-8")
        nul = raw.find(b"\0")  # after the UTF-8 check: its message names the first problem
        if nul >= 0:
            raise StudyError(f"{path}: cannot read study file: holds a NUL byte at offset "
                             f"{nul} (valid: text without NUL)")
        data = tomllib.loads(text)
    except UnicodeDecodeError:
        raise StudyError(f"{path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"{path}: malformed TOML ({err})") from None
    return parse_study(data, path=path, text=text)


def parse_study(data: Mapping[str, Any], *, path: str = "<study>", text: str = "") -> StudyConfig:
    """Validate a parsed study mapping (see :func:`load_study`).

    Returns
    -------
    StudySpec
        An instance of the kind's spec type (:data:`SPEC_TYPES`), e.g. :class:`UQSpec`.
    """
    schemas = table_schemas()
    for table in data:
        if table not in schemas:
            raise StudyError(f"{path}: [{table}]: unknown table (valid: {', '.join(schemas)})")
    t = {name: _check(path, name, data.get(name, {}), schema)
         for name, schema in schemas.items()}
    study = t["study"]
    for key in ("name", "kind"):
        if key not in study:
            raise StudyError(f"{path}: [study] {key}: missing (required: name, kind)")
    kind = registry.get(study["kind"])
    spec_type = kind.spec_type()
    _check_kind_tables(path, kind, data)
    kw: dict[str, Any] = {
        "name": study["name"], "kind": study["kind"], "title": study.get("title", study["name"]),
        "seed": study.get("seed", 0), "path": path, "text": text,
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
        "model": ModelConfig(**{k: (tuple(v) if k == "soils" else v)
                                for k, v in t["model"].items()}),
        "noise": _make(NoiseConfig, split_noise(t["noise"])[0]),
        "pce": _pce_config(path, t["pce"]),
        "priors": dict(t["priors"]),
    }
    kw.update(_sobol_fields(path, t["sobol"]))
    kw["gamma"] = _gamma_grid(path, t["gamma"])
    if "names" in t["inputs"]:
        kw["inputs"] = tuple(t["inputs"]["names"])
    for key in t["priors"]:
        if key not in kw.get("inputs", UQ_INPUTS):
            raise StudyError(f"{path}: [priors] {key}: not an uncertain input of this study "
                             f"(valid: {', '.join(kw.get('inputs', UQ_INPUTS))})")
    if (kw["pce"].coordinates == "steady_slope"
            and ("mu_0" not in kw.get("inputs", UQ_INPUTS) or kw["pce"].method != "regression")):
        raise StudyError(f"{path}: [pce] coordinates: 'steady_slope' needs mu_0 among the "
                         "[inputs] names and method = 'regression' (or use 'inputs')")
    for key in kw.get("inputs", ()):
        if key not in UQ_INPUTS and key not in t["priors"]:
            raise StudyError(f"{path}: [priors.{key}]: missing: {key} is an uncertain input "
                             f"without a default prior (valid: {PRIOR_KINDS_TEXT})")
    if "treatment" in t["domain"]:
        kw["domain_treatment"] = t["domain"]["treatment"]
    sweep = t["sweep"]
    for key in ("soils", "rpms", "gravities", "tolerances"):
        if key in sweep:
            conv = str if key == "soils" else float
            kw[key] = tuple(conv(x) for x in sweep[key])
    kw.update(t["run"])
    parse = kind.parser()
    try:
        kw.update(parse(path, t, data) if parse else _own_fields(kind, t))
    except ValueError as err:
        raise StudyError(str(err)) from None
    names = {f.name for f in fields(spec_type)}
    spec = spec_type(**{k: v for k, v in kw.items() if k in names})
    return replace(spec, **_scene(path, data, t["soil"], t["drill"], spec))


def _own_fields(kind: registry.Kind, t: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The default ``parse`` of a kind: each key of its own tables is the spec field of that
    name (a list becomes a tuple, of floats if it holds numbers)."""
    out: dict[str, Any] = {}
    for table in kind.table_schemas():
        if table in _SHARED:
            continue
        for key, value in t[table].items():
            if isinstance(value, list):
                value = tuple(float(x) if isinstance(x, int | float) and not isinstance(x, bool)
                              else x for x in value)
            out[key] = value
    return out


def parse_calibration(path: str, t: Mapping[str, Mapping[str, Any]],
                      data: Mapping[str, Any]) -> dict[str, Any]:
    """The ``calibration`` kind's fields: [data], [predict], [mcmc] and the [noise] estimate
    keys (:func:`~auger_uq.calibration.schema.check_calibration_tables`)."""
    return {"calibration": check_calibration_tables(path, CALIBRATION_KIND, {
        **{k: t[k] for k in ("data", "predict", "mcmc")}, "noise": split_noise(t["noise"])[1]})}


def parse_plan(path: str, t: Mapping[str, Mapping[str, Any]],
               data: Mapping[str, Any]) -> dict[str, Any]:
    """The ``plan`` kind's fields: [plan] and [posterior]
    (:func:`~auger_uq.spec.plan.check_plan_tables`)."""
    return {"plan": check_plan_tables(path, "plan", {**t, "model": data.get("model", {})})}


def _check_kind_tables(path: str, study_kind: registry.Kind, data: Mapping[str, Any]) -> None:
    """Refuse a table the study's kind does not read (:data:`KIND_TABLES`), a [sweep] key
    it does not read, and a key another kind added to a shared table.

    [sweep] is shared: its keys are fields of the spec types (``soils``, ``rpms``,
    ``gravities``, ``tolerances``) and a kind reads only those of its type.
    """
    kind, spec_type = study_kind.name, study_kind.spec_type()
    read = spec_tables(spec_type)
    if kind in SCENE_REFUSED and any(t in data for t in _SCENE_TABLES):
        return  # refused with its reason by _scene
    for table in data:
        if table not in read:
            raise StudyError(f"{path}: [{table}]: not read by kind {kind!r}, it would be "
                             f"ignored (valid tables of {kind!r}: {', '.join(read)})")
    keys = [f.name for f in fields(spec_type) if "sweep" in f.metadata.get("tables", ())]
    for key in data.get("sweep", {}):
        if key not in keys:
            raise StudyError(f"{path}: [sweep] {key}: not read by kind {kind!r}, it would be "
                             f"ignored (valid keys of [sweep] for {kind!r}: {', '.join(keys)})")
    for (table, key), owner in _extension_keys().items():
        if owner != kind and key in data.get(table, {}):
            raise StudyError(f"{path}: [{table}]: only for kind = '{owner}'")


def _scene(path: str, data: Mapping[str, Any], soil_t: Mapping[str, Any],
           drill_t: Mapping[str, Any], spec: StudySpec) -> dict[str, Any]:
    """The [soil] and [drill] tables resolved and validated once, with the solvers' rule.

    :func:`~auger_uq.scenario.scene.resolve_soil` and
    :func:`~auger_uq.scenario.scene.resolve_drill` (the rule
    ``auger-uq solve`` applies too); a kind in :data:`SCENE_REFUSED` refuses both tables.
    Returns the :class:`SceneSpec` fields to set on ``spec``.
    """
    out: dict[str, Any] = {}
    if not soil_t and not drill_t:
        return out
    kind = spec.kind
    if not isinstance(spec, SceneSpec):  # the kinds of SCENE_REFUSED
        table = "soil" if soil_t else "drill"
        raise StudyError(f"{path}: [{table}]: kind {kind!r} takes no user soil or drill: "
                         f"{SCENE_REFUSED[kind]} (valid: remove [{table}])")
    try:
        geometry = resolve_drill(drill_t)
    except SceneError as err:
        raise StudyError(f"{path}: [drill] {err.key}: {err.problem}") from None
    if drill_t:
        out["geometry"] = geometry
    if soil_t:
        for table, key in (("model", "soil"), ("model", "soils"), ("sweep", "soils")):
            if key in data.get(table, {}):
                raise StudyError(f"{path}: [{table}] {key}: not allowed with a [soil] table "
                                 "(the study runs on the [soil] soil; valid: [soil] base = "
                                 "\"I\" or \"II\")")
        values = {k: v for k, v in soil_t.items() if k != "base"}
        try:
            user = resolve_soil(values, base=soil_t.get("base", ""), geometry=geometry)
        except SceneError as err:
            raise StudyError(f"{path}: [soil] {err.key}: {err.problem}") from None
        out.update(user_soil=user.soil, repose_deg=user.repose_deg, soil_base=user.base)
        return out
    # the preset soil(s) of the study on the user's drill: their eta must fit its groove
    for name in spec.preset_soils():
        try:
            soil_preset(name).validate(geometry)
        except InputError as err:
            raise StudyError(f"{path}: [drill]: Soil-{name}'s {err} (valid: a groove "
                             "deeper than the soil's eta, or a [soil] eta)") from None
    return out


def _make(cls, table: Mapping[str, Any]):
    return cls(**table)


def _sobol_fields(path: str, table: Mapping[str, Any]) -> dict[str, Any]:
    """[sobol] parsed straight into the engine's :class:`~auger_uq.uq.IndexSettings`, whose
    checks are the rules between keys; the study file adds its ranges per key
    (:data:`_SHARED`), that ``max_replicates`` needs a ``target_half_width``, and
    ``keep_samples`` (a spec field of its own: not an engine setting)."""
    keys = {k: v for k, v in table.items() if k != "keep_samples"}
    try:
        settings = IndexSettings(**keys)
    except ValueError as err:
        key, _, problem = str(err).splitlines()[0].removeprefix("IndexSettings.").partition(
            ": ")
        raise StudyError(f"{path}: [sobol] {key}: {problem}") from None
    if "max_replicates" in keys and "target_half_width" not in keys:
        raise StudyError(f"{path}: [sobol] target_half_width: required with max_replicates")
    return {"sobol": settings, "keep_samples": table.get("keep_samples", True)}


def _pce_config(path: str, table: Mapping[str, Any]) -> PCEConfig:
    """[pce] checked by the engine's own rules (:class:`~auger_uq.uq.pce.PCESettings`)."""
    pce = PCEConfig(**table)
    try:
        pce.settings()
    except ValueError as err:
        field_, _, problem = str(err).splitlines()[0].removeprefix("PCESettings.").partition(
            ": ")
        key = {"degrees": "max_degree"}.get(field_, field_)
        if key == "n_samples":
            problem = ("must be 0 (automatic: twice the number of terms) or a power of two "
                       f">= 2, got {pce.n_samples}")
        if key == "max_samples":
            problem = ("must be 0 (no growth) or a power of two in [n_samples, 1048576], "
                       f"got {pce.max_samples}")
        raise StudyError(f"{path}: [pce] {key}: {problem}") from None
    return pce


def _gamma_grid(path: str, table: Mapping[str, Any]) -> tuple[float, ...]:
    if not table:
        return DEFAULT_GAMMA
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
    grid = tuple(float(f"{x:.6g}") for x in r)
    if len(set(grid)) != len(grid):
        raise StudyError(f"{path}: [gamma] n: {n} points between {lo:g} and {hi:g} repeat "
                         "values at the grid's 6 significant digits (valid: fewer points or "
                         "a wider range)")
    return grid
