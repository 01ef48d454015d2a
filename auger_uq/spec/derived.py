"""What a study spec determines: its soil, inputs, zeta model, scene and provenance."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from auger_uq import __version__
from auger_uq._base.provenance import CONVENTIONS, PROVENANCE_PACKAGES
from auger_uq._base.provenance import provenance_attrs as provenance
from auger_uq.model import physics as ph
from auger_uq.model.batch import BatchOptions
from auger_uq.model.params import (
    DEFAULT_SOIL,
    REPOSE_ANGLE_DEG,
    SOIL_FIELDS,
    SOLVER_SOIL_FIELDS,
    Geometry,
    Soil,
    soil_preset,
)
from auger_uq.scenario.priors import i_0_formula, scene_nominals, soil_priors, study_inputs
from auger_uq.scenario.scene import USER_SOIL
from auger_uq.scenario.zeta_model import DomainPredicate, ZetaModel
from auger_uq.spec.study_file import BreakdownSpec, InputsSpec, SceneSpec, StudyConfig, UQSpec


def study_attrs(config: StudyConfig, settings: dict[str, Any]) -> dict[str, Any]:
    """What a report needs of the study: its name, kind and model settings (as JSON).

    Reports read these attributes (:func:`auger_uq.outputs.report.StudyHeader.of`), never
    the study file: a dataset is self-describing.
    """
    return {"study_name": config.name, "study_kind": config.kind,
            "study_settings": json.dumps(settings, sort_keys=True)}


def provenance_attrs(config: StudyConfig, settings: dict[str, Any], *,
                     history: str | None = None,
                     packages: tuple[str, ...] = PROVENANCE_PACKAGES) -> dict[str, Any]:
    """CF global attributes with the study file, its hash, seed and versions.

    :func:`auger_uq._base.provenance.provenance_attrs` of the study file, after the
    study's name, kind and settings (:func:`study_attrs`).

    Parameters
    ----------
    config : StudyConfig
        The study.
    settings : dict
        Its model settings (``study_settings`` and ``source``, as JSON).
    history : str, optional
        Global ``history``; default: which auger_uq made it from which file.
    packages : tuple of str
        Packages whose versions are recorded.
    """
    text = f"created by auger_uq {__version__} from {Path(config.path).name}"
    return {"Conventions": CONVENTIONS, **study_attrs(config, settings), **provenance(
        title=config.title,
        source=f"auger_uq {__version__}; settings: {json.dumps(settings, sort_keys=True)}",
        history=text if history is None else history, study_text=config.text,
        study_sha256=config.sha256, seed=config.seed, packages=packages)}


def soil_label(config: SceneSpec, soil: str | None = None) -> str:
    """``"user"`` for a [soil] table, else the preset name."""
    return USER_SOIL if config.user_soil is not None else (soil or config.model.soil)


def soil_of(config: SceneSpec, soil: str | None = None) -> Soil:
    """The nominal soil of a study: its [soil] table, else the preset ``soil``."""
    return config.user_soil or soil_preset(soil or config.model.soil)


def soil_values(config: SceneSpec) -> tuple[tuple[str, float], ...]:
    """(field, value) of the user soil for :class:`ZetaModel` (``()`` for a preset)."""
    if config.user_soil is None:
        return ()
    return tuple((f, float(getattr(config.user_soil, f))) for f in SOLVER_SOIL_FIELDS)


def base_soil(config: SceneSpec, soil: str | None = None) -> str:
    """The preset a study's model builds on: for a [soil] table its ``base`` (else
    :data:`~auger_uq.model.params.DEFAULT_SOIL`), else ``soil`` or the [model] soil."""
    if config.user_soil is not None:
        return config.soil_base or DEFAULT_SOIL
    return soil or config.model.soil


def zeta_model(config: UQSpec | BreakdownSpec, *, soil: str | None = None,
               gravity: float | None = None,
               output: str = "zeta", gamma: tuple[float, ...] | None = None) -> ZetaModel:
    """The :class:`ZetaModel` of a study's [model], [soil] and [drill] tables and inputs."""
    m = config.model
    return ZetaModel(parameters=tuple(config.inputs), gamma=tuple(gamma or config.gamma),
                     soil=base_soil(config, soil), rpm=m.rpm, friction=m.friction,
                     gravity=m.gravity if gravity is None else gravity, depth=m.depth,
                     options=BatchOptions(), output=output, geometry=config.geometry,
                     soil_values=soil_values(config))


def inputs_of(config: InputsSpec, soil: str | None = None):
    """The study's uncertain inputs (defaults of the soil, overridden by [priors]).

    A [soil] table's defaults (or a preset's on a [drill] that is not the paper's)
    follow the presets' rules from its own values (:func:`auger_uq.scenario.priors.soil_priors`),
    I_0 between the paper's formula on the study's drill and the given I_0.
    """
    if config.user_soil is None and config.geometry == Geometry():
        return study_inputs(soil or config.model.soil, config.inputs, config.priors)
    name = soil or config.model.soil
    user, geo = soil_of(config, name), config.geometry
    repose = config.repose_deg if config.user_soil is not None else REPOSE_ANGLE_DEG[name]
    _, beta, *_ = ph.helix_geometry(geo.r_i, user.eta, geo.pitch)
    defaults = soil_priors(user, repose, i_0_formula(user.psi, beta))
    return study_inputs(defaults, config.inputs, config.priors, scene_nominals(user, geo))


def scene_attrs(config: SceneSpec, soil: str) -> dict[str, str]:
    """Dataset attributes naming the soil and the drill a study ran on."""
    s, geo = soil_of(config, soil), config.geometry
    values = ", ".join(f"{f} = {getattr(s, f):g}" for f in SOIL_FIELDS)
    if config.user_soil is not None:
        base = f", base Soil-{config.soil_base}" if config.soil_base else ""
        name = f"user soil ([soil] table{base}, repose angle {config.repose_deg:g} deg)"
    else:
        name = f"Soil-{soil} (Table 1)"
    drill = "the paper's drill" if geo == Geometry() else "user drill ([drill] table)"
    inputs = config.inputs if isinstance(config, InputsSpec) else ()
    uncertain = {part: [p for p in inputs if (p in ("r_i", "r_o", "pitch")) == is_drill]
                 for part, is_drill in (("soil", False), ("drill", True))}
    note = {part: (f"; uncertain: {', '.join(names)} (the values given are nominal)"
                   if names else "")
            for part, names in uncertain.items()}
    return {"soil": f"{name}: {values} (SI){note['soil']}",
            "drill": f"{drill}"
                     f": r_i = {geo.r_i:g} m, r_o = {geo.r_o:g} m, pitch = {geo.pitch:g} m"
                     f"{note['drill']}"}


def domain_of(config: InputsSpec, soil: str) -> DomainPredicate:
    """The domain rule of a study's inputs on its scene (``soil``: a preset or ``"user"``)."""
    return DomainPredicate(tuple(config.inputs), base_soil(config, soil), geometry=config.geometry,
                           soil_values=soil_values(config))
