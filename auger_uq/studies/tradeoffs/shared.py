"""What the three datasets of the ``tradeoffs`` study share: their names, their
timed variables, attribute and dataset builders, a median timer."""

import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numba

PARTS: tuple[str, ...] = ("work_precision", "uq_accuracy_cost", "ladder")
"""The datasets of the study, in order (plus ``ladder_error_model_SOIL``)."""

TIMING_VARIABLES: dict[str, tuple[str, ...]] = {
    "work_precision": ("seconds_per_sample", "seconds_reference"),
    "uq_accuracy_cost": ("reference_seconds",),
    "ladder": ("cost", "calibration_seconds", "seconds_top_everywhere", "seconds_ladder",
               "time_saved_estimate", "sweep_time_saved_estimate"),
    "ladder_error_model": ("cost",),
}
"""Variables of each dataset that are wall times or follow from them [s or -]."""

MAX_EXTRAPOLATED_FRACTION = 0.01
"""PCE indices are flagged when more than this share of their design fails [-]."""


def _one(long_name: str, units: str = "1", **extra: Any) -> dict[str, Any]:
    return {"units": units, "long_name": long_name, **extra}


def _part_attrs(part: str, seed: int, quick: bool, solver: str, **extra: Any) -> dict[str, Any]:
    """Attributes of one dataset: what it is, the solver used, where it was measured."""
    return {"title": f"auger_uq tradeoffs: {part}", "seed": int(seed), "quick": int(quick),
            "solver": solver, "machine_cpus": int(os.cpu_count() or 0),
            "numba_threads": int(numba.get_num_threads()), **extra}


def _build(spec: dict[str, tuple[tuple[str, ...], dict[str, Any]]],
           data: dict[str, Any]) -> dict[str, tuple[tuple[str, ...], Any, dict[str, Any]]]:
    """Dataset variables from a spec (name -> dims, attributes) and the arrays."""
    return {name: (dims, data[name], attrs) for name, (dims, attrs) in spec.items()}


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[Any, float]:
    """The result of the last call of ``fn`` and the median wall time of ``repeats`` [s]."""
    times, out = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


