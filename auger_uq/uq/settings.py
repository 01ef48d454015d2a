"""Settings of a UQ run: the index designs' sizes and targets, the provenance of the
dataset, and the memory plan of the engine (:func:`estimate_peak_bytes`)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from auger_uq._base.provenance import PROVENANCE_PACKAGES, package_versions  # noqa: F401 (re-exported)
from auger_uq.uq.sobol import _check_power_of_two

MOMENT_REPLICATES = 64
"""The surrogate's moments and quantiles use the base rows of its first replicates only
(64 x surrogate_n_base rows, 2^20 at surrogate_n_base 16384), so
that their memory does not grow with ``max_surrogate_replicates``."""


@dataclass(frozen=True)
class IndexSettings:
    """Design sizes and intervals of the index estimators.

    Parameters
    ----------
    n_base : int
        Blocks (base samples) per replicate, a power of two; a block has
        ``2^d`` rows for ``d`` inputs (the noise included), of which ``2^k``
        need a model solve (``k`` model inputs).
    replicates : int
        Independent replicates R to start with (>= 10): scramblings of the
        Sobol' design, or batches of the rejection sampler.
    target_half_width : float or None
        Add replicates, gamma by gamma, until every S1, ST and Shapley
        half-width at that gamma (with and without noise) is at most this [-],
        or ``max_replicates`` is reached. None: ``replicates`` everywhere.
    max_replicates : int or None
        Cap of the growth (>= replicates); None: ``replicates``.
    conf_level : float
        Level of the Student-t intervals over replicates, in (0, 1).
    surrogate_n_base, surrogate_replicates : int
        The same design on the PCE surrogate (cheap: Monte Carlo on it).
    max_surrogate_replicates : int
        Cap of the surrogate's replicates, gamma by gamma (>= surrogate_replicates),
        grown until its half-widths are at most 0.9 x ``target_half_width``
        (``SURROGATE_TARGET_SHARE``).
    """

    n_base: int = 256
    replicates: int = 10
    target_half_width: float | None = None
    max_replicates: int | None = None
    conf_level: float = 0.95
    surrogate_n_base: int = 1024
    surrogate_replicates: int = 10
    max_surrogate_replicates: int = 100

    def __post_init__(self) -> None:
        _check_power_of_two("IndexSettings.n_base", self.n_base)
        _check_power_of_two("IndexSettings.surrogate_n_base", self.surrogate_n_base)
        for name in ("replicates", "surrogate_replicates"):
            r = getattr(self, name)
            if isinstance(r, bool) or not isinstance(r, int) or r < 10:
                raise ValueError(f"IndexSettings.{name}: must be an int >= 10, got {r!r}")
        cap = self.replicates if self.max_replicates is None else self.max_replicates
        if isinstance(cap, bool) or not isinstance(cap, int) or cap < self.replicates:
            raise ValueError(f"IndexSettings.max_replicates: must be an int >= replicates = "
                             f"{self.replicates}, got {self.max_replicates!r}")
        object.__setattr__(self, "max_replicates", cap)
        cap_s = self.max_surrogate_replicates
        if (isinstance(cap_s, bool) or not isinstance(cap_s, int)
                or not self.surrogate_replicates <= cap_s <= 10_000):
            raise ValueError("IndexSettings.max_surrogate_replicates: must be an int in "
                             f"[surrogate_replicates = {self.surrogate_replicates}, 10000], "
                             f"got {cap_s!r}")
        t = self.target_half_width
        if t is not None and (isinstance(t, bool) or not isinstance(t, int | float)
                              or not 0.0 < t < 1.0):
            raise ValueError(f"IndexSettings.target_half_width: must be in (0, 1) or None, "
                             f"got {t!r}")
        if not 0.0 < self.conf_level < 1.0:
            raise ValueError(f"IndexSettings.conf_level: must be in (0, 1), "
                             f"got {self.conf_level!r}")


@dataclass(frozen=True)
class Provenance:
    """What the dataset records about where it came from.

    Parameters
    ----------
    title : str
        Global ``title``.
    study_text : str
        Full text of the study file (stored with its sha256).
    solver_settings : mapping
        Settings of the model/solver, stored as JSON in ``source``.
    history : str, optional
        Global ``history``; default: the UTC creation time. Pass a fixed
        string for bit-identical reruns.
    """

    title: str = "auger_uq uncertainty-quantification study"
    study_text: str = ""
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    history: str | None = None


MEMORY_LIMIT_BYTES = 2 * 2**30
"""Largest peak a study may plan for (2 GiB); larger designs are refused before any work."""


def estimate_peak_bytes(n_inputs: int, n_gamma: int, settings: IndexSettings,
                        noise: bool = True, pce_samples: int = 0) -> int:
    """Planned peak of the arrays of :func:`run_uq` [bytes] (interpreter not included).

    The direct design at its cap (``max_replicates * n_base * 2^d`` rows,
    ``d`` counting the noise) holds per row the design, zeta, zeta_obs and the
    status, twice (the model's and the surrogate's values on the same rows),
    and once more when the dataset is assembled; the surrogate's replicates
    are streamed (one at a time) and the PCE design is small. A factor 1.25
    covers the temporaries of one evaluation.
    """
    d = n_inputs + (1 if noise else 0)
    rows = int(settings.max_replicates) * settings.n_base * (1 << d)  # type: ignore[arg-type]
    per_row = 8 * (2 * d + n_gamma * (2 * (3 if noise else 2) + 2))
    surrogate_rows = settings.surrogate_n_base * (1 << d)
    per_surrogate_row = 8 * (d + 3 * n_gamma) + 8 * n_gamma * 4
    base_rows = 8 * min(settings.max_surrogate_replicates, MOMENT_REPLICATES) * (
        settings.surrogate_n_base * n_gamma * (2 if noise else 1) * 2)  # kept base rows,
    # and their copy when joined for the moments
    pce = pce_samples * 8 * (n_inputs + 2 * n_gamma + 200)
    return int(1.25 * (rows * per_row + surrogate_rows * per_surrogate_row + base_rows + pce))


def _settings_json(obj: Any) -> str:
    return json.dumps(dataclasses.asdict(obj), sort_keys=True)


