"""Study-file tables of the ``plan`` kind: ``[plan]`` and ``[posterior]``.

A leaf module (no imports from the package) so that :mod:`auger_uq.spec.study_file`
can extend its schema with it, as it does with the calibration kind's tables. Each
entry of :data:`PLAN_TABLES` is ``key -> (type, check, valid-range text)``, the layout
of ``auger_uq.spec.study_file._TABLES``; :func:`check_plan_tables` turns the validated
tables into a :class:`PlanConfig`.

The drive grid is ``rpm`` and ``speed`` lists, or ranges ``rpm_min``, ``rpm_max``,
``rpm_n`` (and ``speed_min``, ``speed_max``, ``speed_n``) spaced linearly; the speed is
the penetration speed v in mm/min.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from auger_uq._base.values import in_range, is_number

PLAN_KIND = "plan"
RPM_LIMITS = (1.0, 1000.0)
"""Rotation rate [rev/min] of a plan grid (the batch solver's checked range)."""
SPEED_LIMITS = (0.1, 100_000.0)
"""Penetration speed [mm/min] of a plan grid."""
GRID_MAX = 200
"""Most points along either axis of a plan grid."""
DEFAULT_SAMPLES = 1000
"""Draws per grid point: the prior's, or the posterior's (all of them when it has fewer)."""
CONF_LEVEL = 0.95
"""Level of the Clopper-Pearson interval of each probability."""


def _grid_list(lo: float, hi: float, unit: str) -> tuple[Any, str]:
    def ok(v: list) -> bool:
        return (0 < len(v) <= GRID_MAX and all(is_number(x) and lo <= x <= hi for x in v)
                and len({float(x) for x in v}) == len(v))

    return ok, (f"a list of at most {GRID_MAX} distinct numbers in [{lo:g}, {hi:g}] "
                f"({unit})")


_RPM_OK, _RPM_TEXT = _grid_list(*RPM_LIMITS, "rev/min")
_SPEED_OK, _SPEED_TEXT = _grid_list(*SPEED_LIMITS, "mm/min")


PLAN_TABLES: dict[str, dict[str, tuple]] = {
    "plan": {
        "rpm": (list, _RPM_OK, _RPM_TEXT),
        "rpm_min": (float, in_range(*RPM_LIMITS), "in [1, 1000] rev/min"),
        "rpm_max": (float, in_range(*RPM_LIMITS), "in [1, 1000] rev/min"),
        "rpm_n": (int, in_range(2, GRID_MAX), f"an integer in [2, {GRID_MAX}]"),
        "speed": (list, _SPEED_OK, _SPEED_TEXT),
        "speed_min": (float, in_range(*SPEED_LIMITS), "in [0.1, 1e5] mm/min"),
        "speed_max": (float, in_range(*SPEED_LIMITS), "in [0.1, 1e5] mm/min"),
        "speed_n": (int, in_range(2, GRID_MAX), f"an integer in [2, {GRID_MAX}]"),
        "zeta_min": (float, lambda v: 0.0 < v < 1.0, "in (0, 1)"),
        "probability": (float, lambda v: 0.5 <= v < 1.0, "in [0.5, 1)"),
        "torque_max": (float, lambda v: 0.0 < v <= 1e6, "in (0, 1e6] N m"),
        "time_max": (float, lambda v: 0.0 < v <= 1e7, "in (0, 1e7] min"),
        "samples": (int, in_range(50, 100_000), "an integer in [50, 100000]"),
        "test_gammas": (list, lambda v: 0 < len(v) <= 50 and all(is_number(x) and x > 1 for x in v)
                        and len({float(x) for x in v}) == len(v),
                        "a list of at most 50 distinct numbers > 1 (candidate test gammas, "
                        "with [posterior] only)"),
    },
    "posterior": {
        "path": (str, lambda v: bool(v.strip()),
                 "the NAME.nc of a calibration study, relative to the study file"),
    },
}
"""New tables: ``[plan]`` (the drive grid, the target and the limits) and ``[posterior]``."""


@dataclass(frozen=True)
class PlanConfig:
    """The ``[plan]`` and ``[posterior]`` tables of a plan study, validated.

    Attributes
    ----------
    rpm : tuple of float
        Rotation rates of the grid [rev/min], increasing.
    speed : tuple of float
        Penetration speeds of the grid [mm/min], increasing.
    zeta_min : float
        Sampling efficiency to reach [-].
    probability : float
        Probability with which it must be reached [-] (by the interval's lower bound).
    torque_max : float
        Torque limit on the 95 % quantile of T(H) [N m] (inf: none).
    time_max : float
        Limit on the drilling time H / v [min] (inf: none).
    samples : int
        Draws per grid point.
    posterior : str
        ``[posterior] path`` as written ("": the prior of [inputs] and [priors]).
    test_gammas : tuple of float
        Candidate test gammas of the calibration rig to rank by the narrowing of the
        prediction at the recommended point one more measurement there would give
        (``()``: none; with [posterior] only).
    """

    rpm: tuple[float, ...] = ()
    speed: tuple[float, ...] = ()
    zeta_min: float = 0.5
    probability: float = 0.95
    torque_max: float = math.inf
    time_max: float = math.inf
    samples: int = DEFAULT_SAMPLES
    posterior: str = ""
    test_gammas: tuple[float, ...] = ()


def _axis(path: str, table: Mapping[str, Any], name: str) -> tuple[float, ...]:
    """The ``rpm`` or ``speed`` axis: its list, or its linear range."""
    keys = (f"{name}_min", f"{name}_max", f"{name}_n")
    if name in table:
        extra = [k for k in keys if k in table]
        if extra:
            raise ValueError(f"{path}: [plan] {extra[0]}: not allowed with {name!r} "
                             f"(valid: a {name} list, or {', '.join(keys)})")
        return tuple(sorted(float(x) for x in table[name]))
    missing = [k for k in keys if k not in table]
    if missing:
        raise ValueError(f"{path}: [plan] {missing[0]}: missing (valid: a {name} list, or "
                         f"{', '.join(keys)})")
    lo, hi, n = table[keys[0]], table[keys[1]], table[keys[2]]
    if not hi > lo:
        raise ValueError(f"{path}: [plan] {keys[1]}: must be > {keys[0]} = {lo:g}, got {hi:g}")
    grid = tuple(float(f"{lo + (hi - lo) * i / (n - 1):.6g}") for i in range(n))
    if len(set(grid)) != n:
        raise ValueError(f"{path}: [plan] {keys[2]}: {n} points between {lo:g} and {hi:g} "
                         "repeat values at 6 significant digits (valid: fewer points)")
    return grid


def check_plan_tables(path: str, kind: str, tables: Mapping[str, Mapping[str, Any]]
                      ) -> PlanConfig | None:
    """The plan settings of a parsed study; errors name the file and key.

    Parameters
    ----------
    path : str
        The study file (for messages).
    kind : str
        ``[study] kind``.
    tables : mapping
        Validated tables ``plan``, ``posterior``, and the study's ``model``, ``inputs``
        and ``priors`` (a plan reads its rotation rates from [plan], and with a
        [posterior] its uncertain inputs from the posterior).

    Returns
    -------
    PlanConfig or None
        None for other kinds.

    Raises
    ------
    ValueError
        One line ``FILE: [table] key: problem (valid: ...)``.
    """
    if kind != PLAN_KIND:
        return None
    plan = tables.get("plan", {})
    if not plan:
        raise ValueError(f"{path}: [plan]: missing (required for kind 'plan': the rpm and "
                         "speed grid, zeta_min, probability)")
    for key in ("zeta_min", "probability"):
        if key not in plan:
            raise ValueError(f"{path}: [plan] {key}: missing (required for kind 'plan')")
    for key in ("rpm", "soils"):
        if key in tables.get("model", {}):
            raise ValueError(f"{path}: [model] {key}: not used by kind 'plan' (valid: the "
                             "[plan] rpm grid; one soil: [model] soil or a [soil] table)")
    posterior = str(tables.get("posterior", {}).get("path", ""))
    if "test_gammas" in plan and not posterior:
        raise ValueError(f"{path}: [plan] test_gammas: needs a [posterior] (the candidates "
                         "are ranked by reweighting a calibration's posterior draws)")
    if posterior:
        for table in ("inputs", "priors"):
            if tables.get(table):
                raise ValueError(f"{path}: [{table}]: not used with [posterior], whose draws "
                                 "are the uncertain inputs (valid: remove it, or remove "
                                 "[posterior] to plan from the prior)")
    return PlanConfig(rpm=_axis(path, plan, "rpm"), speed=_axis(path, plan, "speed"),
                      zeta_min=float(plan["zeta_min"]), probability=float(plan["probability"]),
                      torque_max=float(plan.get("torque_max", math.inf)),
                      time_max=float(plan.get("time_max", math.inf)),
                      samples=int(plan.get("samples", DEFAULT_SAMPLES)), posterior=posterior,
                      test_gammas=tuple(sorted(float(x) for x in plan.get("test_gammas", ()))))
