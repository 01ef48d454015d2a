"""Study-file tables of the ``calibration`` kind.

It imports only from :mod:`auger_uq._base`, so that :mod:`auger_uq.spec.study_file`
can extend its schema with it. Each entry is ``key -> (type, check, valid-range
text)``, the layout of ``auger_uq.spec.study_file._TABLES``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from auger_uq._base.values import is_number

CALIBRATION_KIND = "calibration"


CALIBRATION_TABLES: dict[str, dict[str, tuple]] = {
    "data": {
        "path": (str, lambda v: bool(v.strip()), "a CSV file path, relative to the study file"),
        "truth": (dict, lambda v: len(v) > 0 and all(is_number(x) for x in v.values()),
                  "a table of the known true values of a synthetic study, NAME = number "
                  "(SI units)"),
    },
    "predict": {
        "gamma": (list, lambda v: len(v) > 0 and all(is_number(x) and x > 1 for x in v),
                  "a non-empty list of numbers > 1"),
    },
    "mcmc": {
        "walkers": (int, lambda v: 8 <= v <= 4096 and v % 2 == 0,
                    "an even integer in [8, 4096]"),
        "max_steps": (int, lambda v: 100 <= v <= 10_000_000, "an integer in [100, 1e7]"),
        "check_every": (int, lambda v: 10 <= v <= 1_000_000, "an integer in [10, 1e6]"),
        "r_hat_max": (float, lambda v: 1.0 < v <= 2.0, "in (1, 2]"),
        "ess_bulk_min": (float, lambda v: 10 <= v <= 1e7, "in [10, 1e7]"),
        "draws": (int, lambda v: 100 <= v <= 100_000, "an integer in [100, 100000]"),
        "grid_n": (int, lambda v: 2 <= v <= 500, "an integer in [2, 500]"),
    },
}
"""New tables: ``[data]``, ``[predict]``, ``[mcmc]`` (sampler settings)."""

NOISE_KEYS: dict[str, tuple] = {
    "estimate": (bool, lambda v: True, "true or false"),
    "sigma_min": (float, lambda v: 0 < v < 10, "in (0, 10)"),
    "sigma_max": (float, lambda v: 0 < v <= 10, "in (0, 10]"),
}
"""Keys added to ``[noise]``: infer sigma (log-uniform prior on [sigma_min, sigma_max])."""

NOISE_DEFAULTS: dict[str, Any] = {"estimate": False, "sigma_min": 0.01, "sigma_max": 0.5}


def split_noise(noise: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split a validated ``[noise]`` table into the UQ keys and the calibration keys."""
    base = {k: v for k, v in noise.items() if k not in NOISE_KEYS}
    extra = {k: v for k, v in noise.items() if k in NOISE_KEYS}
    return base, extra


def check_calibration_tables(path: str, kind: str, tables: Mapping[str, Mapping[str, Any]]
                             ) -> dict[str, dict[str, Any]]:
    """The calibration settings of a parsed study; errors name the file and key.

    Parameters
    ----------
    path : str
        The study file (for messages).
    kind : str
        ``[study] kind``.
    tables : mapping
        Validated tables ``data``, ``predict``, ``mcmc`` and the calibration keys of
        ``noise`` (see :func:`split_noise`).

    Returns
    -------
    dict
        ``{"data": ..., "predict": ..., "mcmc": ..., "noise": ...}`` (empty for other kinds).

    Raises
    ------
    ValueError
        ``FILE: [table] key: problem`` (the caller turns it into a StudyError).
    """
    given = [t for t in ("data", "predict", "mcmc") if tables.get(t)]
    given += [f"noise] {k}" for k in tables.get("noise", {})]
    if kind != CALIBRATION_KIND:
        if given:
            raise ValueError(f"{path}: [{given[0].split(']')[0]}]: only for kind = "
                             f"'{CALIBRATION_KIND}'")
        return {}
    if "path" not in tables.get("data", {}):
        raise ValueError(f"{path}: [data] path: missing (required for kind = 'calibration': "
                         "a CSV file with columns gamma, zeta)")
    noise = {**NOISE_DEFAULTS, **tables.get("noise", {})}
    if not noise["sigma_min"] < noise["sigma_max"]:
        raise ValueError(f"{path}: [noise] sigma_max: must be > sigma_min = "
                         f"{noise['sigma_min']:g}, got {noise['sigma_max']:g}")
    return {"data": dict(tables.get("data", {})), "predict": dict(tables.get("predict", {})),
            "mcmc": dict(tables.get("mcmc", {})), "noise": noise}
