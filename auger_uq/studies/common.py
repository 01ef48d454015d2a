"""What the study kinds share: the solvers and domain rule their datasets record, the
model settings and scene attributes they store, and the soils they solve."""

from __future__ import annotations

from typing import Any

import numpy as np

from auger_uq._base.status import STATUS_MEANINGS
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import Soil, soil_preset
from auger_uq.scenario.scene import USER_SOIL
from auger_uq.spec.derived import domain_of, scene_attrs, soil_label, soil_values
from auger_uq.spec.study_file import BreakdownSpec, InputsSpec, SceneSpec, StudyError, UQSpec
from auger_uq.uq import TruncatedPrior

BATCH_SOLVER = "auger_uq.model.batch (Radau IIA, per-sample error control)"

DOMAIN_RULE = ("auger_uq.scenario.zeta_model.DomainPredicate: eta in (0, r_o - r_i) and "
               "L = (mu_0/mu_s)(1 + 2 eta/(b cos beta)) < cos(beta) - mu_0 sin(beta), on each "
               "row's drill")

REFERENCE_SOLVER = "auger_uq.model.solver (scipy solve_ivp, LSODA)"


def model_settings(config: SceneSpec, solver: str = BATCH_SOLVER, soil: str | None = None
                   ) -> dict[str, Any]:
    """The model settings a dataset records, with the solver that made its numbers.

    ``soil`` is the soil's label: ``"user"`` for a [soil] table, else the preset.
    """
    m = config.model
    return {"soil": soil_label(config, soil), "friction": m.friction, "gravity": m.gravity,
            "rpm": m.rpm, "depth": m.depth, "solver": solver}


def nominal_lines(config: UQSpec | BreakdownSpec, soil: str, gravity: float
                  ) -> tuple[np.ndarray, ...]:
    """zeta and the steady line zeta_s [-] on the study's gamma grid at the nominal inputs
    of ``soil`` and ``gravity`` [m/s^2] (batch solver)."""
    g = np.asarray(config.gamma, dtype=float)
    geo = config.geometry
    res = solve_batch(g, soil=soil if config.user_soil is None else (config.soil_base or "II"),
                      rpm=config.model.rpm, friction=config.model.friction,
                      gravity=gravity, depth=config.model.depth, r_i=geo.r_i, r_o=geo.r_o,
                      pitch=geo.pitch, **dict(soil_values(config)))
    return res.zeta, res.zeta_steady


def scene_soils(config: SceneSpec, names: tuple[str, ...]) -> dict[str, Soil]:
    """The soils a study solves, by label: its [soil] table alone (label ``"user"``), else the
    presets ``names``."""
    if config.user_soil is not None:
        return {USER_SOIL: config.user_soil}
    return {name: soil_preset(name) for name in names}


DOMAIN_PROBE_DRAWS = 4096
"""Box draws :func:`check_domain_mass` tries (none inside: the domain's share of the box is
below 1e-3 with probability 0.98)."""


def check_domain_mass(config: InputsSpec, soil: str, inputs) -> None:
    """Refuse, before any work, a prior box of which no draw lies in the model's domain.

    A deterministic probe (its own seed, not the study's streams) of
    :data:`DOMAIN_PROBE_DRAWS` box draws through :func:`domain_of`; the truncated-prior
    sampler could not draw from such a box.

    Raises
    ------
    StudyError
        One line naming [priors] and what excluded the draws.
    """
    box = TruncatedPrior(tuple(inputs))
    x = box.box(np.random.default_rng(0).random((DOMAIN_PROBE_DRAWS, box.dim)))
    codes = domain_of(config, soil).code(x)
    if np.any(codes == 0):
        return
    gloss = {1: " (L >= 1)", 2: " (zeta > 1)", 4: " (eta >= r_o - r_i)"}
    why = ", ".join(f"{n} {STATUS_MEANINGS[int(c)]}{gloss.get(int(c), '')}" for c, n in
                    zip(*np.unique(codes, return_counts=True), strict=True))
    raise StudyError(f"{config.path}: [priors]: no draw of the prior box of "
                     f"{', '.join(i.name for i in inputs)} lies in the model's domain (0 of "
                     f"{DOMAIN_PROBE_DRAWS}: {why}) (valid: priors that reach the domain, "
                     "docs/model.md)")


SOIL_COORD_LONG_NAME = "soil: a Table 1 preset, or user (the study's [soil] table)"


def scenes_attrs(config: SceneSpec, soils: tuple[str, ...]) -> dict[str, str]:
    """:func:`scene_attrs` of several soils: one ``soil`` attribute, lines joined by "; "."""
    parts = [scene_attrs(config, s) for s in soils]
    return {"soil": "; ".join(p["soil"] for p in parts), "drill": parts[0]["drill"]}


