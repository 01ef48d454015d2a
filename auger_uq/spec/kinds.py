"""The study kinds, one :class:`Kind` each, registered once: the rest is derived from here.

A kind is its spec type (the dataclass a study file of that kind parses into), the
study-file tables it owns, and its operations: ``compute(spec, map)`` (the result the other
operations read), ``memory(spec)``, ``check(spec)``, ``figures(result, dir)``,
``summarize(result)``, ``render(view, summary)`` and ``findings(summary)``. The study-file
parser (:data:`~auger_uq.spec.study_file.STUDY_KINDS`, the tables), the memory budget,
the pipeline (which alone saves, draws, summarises and publishes), the reports' findings
and :mod:`~auger_uq.outputs.rebuild` all read the registry.

An operation is given as a callable or as ``"module:attribute"``, imported on first use
(as entry points are): the registry sits in the ``spec`` layer while the operations
live in ``studies``, ``outputs`` and ``run``, and a study imports only its own kind's
dependencies (a ``uq`` study never imports emcee, arviz or the ladder, and ``auger-uq
--help`` none of them). Operations a kind leaves out are taken from its ``module``
(same name), else the defaults of :data:`DEFAULTS`.

Adding a kind: one module holding its operations, and one :func:`register` call.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

OPERATIONS: tuple[str, ...] = ("compute", "save", "load", "view", "figures", "files",
                               "summarize", "render", "findings", "check", "memory", "notify")
"""What a kind does; the pipeline calls them in this order of need (see
:func:`auger_uq.run.pipeline.produce`)."""

REPORT_OPERATIONS: tuple[str, ...] = ("render", "findings", "load")
"""Operations looked up in a kind's ``report`` module before its ``module``."""

DEFAULTS: dict[str, str] = {
    "save": "auger_uq.outputs.files:save_netcdf",  # save(result, path): one netCDF file
    "load": "xarray:load_dataset",  # load(path): what render reads when a report is rebuilt
    "view": "auger_uq.spec.kinds:identity",  # view(result): what render reads after a run
    "files": "auger_uq.spec.kinds:nothing",  # files(result, dir): tables besides the figures
    "findings": "auger_uq.spec.kinds:finding_line",  # findings(summary): README lines
    "check": "auger_uq.studies.checks:check_priors",  # check(spec): before anything runs
    "memory": "auger_uq.run.budget:baseline_memory",  # memory(spec): the planned peak
    "notify": "auger_uq.spec.kinds:nothing",  # notify(spec, summary): warnings on stderr
}
"""Operations a kind need not define (``compute``, ``figures``, ``summarize`` and ``render``
have no default)."""


def identity(x: Any) -> Any:
    """``x`` itself (the default ``view``: the result is what its report reads)."""
    return x


def nothing(*args: Any) -> None:
    """Do nothing (the default ``files`` and ``notify``)."""
    return None


def finding_line(summary: Mapping[str, Any]) -> list[str]:
    """The default ``findings``: the summary's ``finding`` as one README line."""
    return [f"- {summary['finding']}"] if "finding" in summary else []


def _resolve(ref: str | Callable | None) -> Any:
    if not isinstance(ref, str):
        return ref
    module, _, attr = ref.partition(":")
    obj = importlib.import_module(module)
    return getattr(obj, attr) if attr else obj


@dataclass(frozen=True)
class Kind:
    """One study kind.

    Parameters
    ----------
    name : str
        The ``[study] kind`` value.
    spec : type or str
        Its spec type, a subclass of :class:`~auger_uq.spec.study_file.StudySpec` whose
        fields' ``metadata["tables"]`` name the tables they come from.
    module : str, optional
        The module holding the operations not given below (by their names, e.g.
        ``compute``); imported on the first use of one.
    report : str, optional
        The module of its report (``render``, ``findings``, ``load`` are looked up there
        first: rebuilding a report or the README imports no study code).
    tables : mapping or str, optional
        Schemas of the tables the kind adds to the study file, ``table -> key -> (type,
        check, valid text)``; a table already known (e.g. ``noise``) gains these keys.
    parse : callable or str, optional
        ``parse(path, tables) -> dict``: the spec fields from the checked tables
        (``tables[name]`` for every table). Default: each key of the kind's own tables
        is the field of that name (lists become tuples, numbers in them floats).
    operations : mapping
        ``name -> callable or "module:attribute"`` for any of :data:`OPERATIONS`.
    """

    name: str
    spec: type | str
    module: str = ""
    report: str = ""
    tables: Mapping[str, Mapping[str, tuple]] | str = field(default_factory=dict)
    parse: Callable[[str, Mapping[str, Any]], dict[str, Any]] | str | None = None
    operations: Mapping[str, Callable | str] = field(default_factory=dict)

    def spec_type(self) -> type:
        """The spec type (imported on first use)."""
        return _resolve(self.spec)

    def table_schemas(self) -> Mapping[str, Mapping[str, tuple]]:
        """The kind's own tables' schemas."""
        return _resolve(self.tables)

    def parser(self) -> Callable[[str, Mapping[str, Any]], dict[str, Any]] | None:
        """The kind's ``parse`` (None: the default rule of the study-file parser)."""
        return _resolve(self.parse)

    def op(self, name: str) -> Callable:
        """The operation ``name``: given, else the module's, else the default."""
        if name not in OPERATIONS:
            raise KeyError(f"{name!r}: not an operation of a kind (valid: {OPERATIONS})")
        if name in self.operations:
            return _resolve(self.operations[name])
        places = (self.report, self.module) if name in REPORT_OPERATIONS else (
            self.module, self.report)
        for place in filter(None, places):
            found = getattr(_resolve(place), name, None)
            if found is not None:
                return found
        if name in DEFAULTS:
            return _resolve(DEFAULTS[name])
        raise AttributeError(f"kind {self.name!r} has no {name!r} (give it in operations or "
                             f"in its module {self.module or '(none)'})")

    def __getattr__(self, name: str) -> Callable:
        """``kind.compute(...)`` for ``kind.op("compute")(...)``."""
        if name in OPERATIONS:
            return self.op(name)
        raise AttributeError(name)


_REGISTRY: dict[str, Kind] = {}


def register(kind: Kind) -> Kind:
    """Add a study kind (a name already registered is replaced); returns it."""
    _REGISTRY[kind.name] = kind
    return kind


def unregister(name: str) -> None:
    """Remove a study kind (a test's toy kind); unknown names are ignored."""
    _REGISTRY.pop(name, None)


def kinds() -> dict[str, Kind]:
    """Every registered kind, by name, in registration order."""
    return dict(_REGISTRY)


def names() -> tuple[str, ...]:
    """The registered kinds' names, in registration order."""
    return tuple(_REGISTRY)


def get(name: str) -> Kind:
    """The kind ``name`` (KeyError naming the registered ones)."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"{name!r}: not a study kind (valid: {list(_REGISTRY)})") from None


_SPEC = "auger_uq.spec.study_file"
_OUT = "auger_uq.outputs"
_BUDGET = "auger_uq.run.budget"
register(Kind("uq", f"{_SPEC}:UQSpec", "auger_uq.studies.uq", f"{_OUT}.uq_report",
              operations={"memory": f"{_BUDGET}:uq_memory",
                          "findings": f"{_OUT}.uq_report:readme_findings"}))
register(Kind("sweep", f"{_SPEC}:SweepSpec", "auger_uq.studies.sweep", f"{_OUT}.sweep_report",
              operations={"memory": f"{_BUDGET}:sweep_memory"}))
register(Kind("transients", f"{_SPEC}:TransientsSpec", "auger_uq.studies.transients",
              f"{_OUT}.transients_report", tables=f"{_SPEC}:TRANSIENTS_TABLES",
              operations={"memory": f"{_BUDGET}:transients_memory",
                          "check": "auger_uq.studies.checks:check_speeds"}))
register(Kind("breakdown", f"{_SPEC}:BreakdownSpec", "auger_uq.studies.breakdown",
              f"{_OUT}.breakdown_report", operations={"memory": f"{_BUDGET}:breakdown_memory"}))
register(Kind("tradeoffs", f"{_SPEC}:TradeoffsSpec", "auger_uq.studies.tradeoffs",
              f"{_OUT}.tradeoffs_report", tables=f"{_SPEC}:TRADEOFFS_TABLES",
              operations={"memory": f"{_BUDGET}:tradeoffs_memory"}))
register(Kind("calibration", f"{_SPEC}:CalibrationSpec", "auger_uq.studies.calibration",
              f"{_OUT}.calibration_report", tables=f"{_SPEC}:CALIBRATION_KIND_TABLES",
              parse=f"{_SPEC}:parse_calibration",
              operations={"memory": f"{_BUDGET}:calibration_memory"}))
register(Kind("plan", f"{_SPEC}:PlanSpec", "auger_uq.studies.plan", f"{_OUT}.plan_report",
              tables="auger_uq.spec.plan:PLAN_TABLES", parse=f"{_SPEC}:parse_plan",
              operations={"memory": f"{_BUDGET}:plan_memory"}))
