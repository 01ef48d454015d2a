"""Shared fixtures: the paper's soils and a memoised reference solve.

The reference solver costs 20 ms to several seconds per call; several tests
look at the same solution (e.g. the Soil-II profiles at 72/144/288 mm/min), so
solutions are memoised for the session by their arguments.
"""

from __future__ import annotations

import os
import signal

# A runner may start the suite as a background job of a non-interactive shell, where
# SIGINT is ignored and the ignore is inherited by every child process; the Ctrl-C tests
# need it deliverable (a Python handler, unlike SIG_IGN, is reset to the default on exec).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
# OpenBLAS's own threads fight for the two cores when the tests run beside other
# work, making the PCE's small solves ~100x slower; one thread is plenty here.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from functools import cache  # noqa: E402

from auger_uq.model.params import SOIL_I, SOIL_II, Drive, Soil  # noqa: E402
from auger_uq.model.solver import Solution, SolverOptions, solve  # noqa: E402

SOILS = {"I": SOIL_I, "II": SOIL_II}


@cache
def _solve(soil: Soil, gamma: float, rpm: float, friction: str, gravity: float,
           options: SolverOptions | None, profiles: bool) -> Solution:
    return solve(soil, Drive.from_gamma(gamma, rpm=rpm), friction=friction, gravity=gravity,
                 options=options, profiles=profiles)


def cached_solve(soil: Soil | str, gamma: float, *, rpm: float = 120.0,
                 friction: str = "mu_i", gravity: float = 9.81,
                 options: SolverOptions | None = None, profiles: bool = False) -> Solution:
    """Memoised :func:`auger_uq.model.solver.solve` at speed ratio ``gamma`` (do not mutate)."""
    soil = SOILS[soil] if isinstance(soil, str) else soil
    return _solve(soil, float(gamma), float(rpm), friction, float(gravity), options, profiles)

