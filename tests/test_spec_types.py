"""One spec type per study kind (issue 14): each kind's type holds only what it reads.

:func:`auger_uq.spec.study_file.parse_study` returns the kind's type
(:data:`~auger_uq.spec.study_file.SPEC_TYPES`); its fields are exactly those of the
tables its kind reads (:data:`~auger_uq.spec.study_file.KIND_TABLES`), plus what every
study has (its file, text and hash).
"""

from __future__ import annotations

import dataclasses

import pytest

from auger_uq.run.pipeline import check_study
from auger_uq.spec.study_file import (
    _TABLES,
    KIND_TABLES,
    SCENE_REFUSED,
    SPEC_TYPES,
    STUDY_KINDS,
    TABLE_ORDER,
    InputsSpec,
    SceneSpec,
    StudyConfig,
    StudyError,
    StudySpec,
    SweepSpec,
    parse_study,
    spec_tables,
)
from auger_uq.studies.checks import study_soils

BASE = {"name", "kind", "title", "seed", "path", "text", "sha256",
        "workers", "scheduler", "chunk_size"}
"""Every kind: [study], [run] and the file itself."""
SCENE = {"model", "user_soil", "repose_deg", "soil_base", "geometry"}
"""[model], [soil], [drill]: every kind that runs the model on a scene."""

EXPECTED_FIELDS: dict[str, set[str]] = {
    "uq": BASE | SCENE | {"gamma", "inputs", "priors", "noise", "sobol", "pce",
                          "domain_treatment", "keep_samples"},
    "sweep": BASE | SCENE | {"gamma", "noise", "soils", "rpms"},
    "transients": BASE | SCENE | {"gamma", "noise", "soils", "speeds_mm_per_min"},
    "breakdown": BASE | SCENE | {"gamma", "inputs", "priors", "sobol", "domain_treatment",
                                 "soils", "gravities", "tolerances"},
    "tradeoffs": BASE | {"accuracy", "quick"},
    "calibration": BASE | SCENE | {"inputs", "priors", "noise", "calibration"},
    "plan": BASE | SCENE | {"inputs", "priors", "plan"},
}
"""What each kind's code reads of its spec (auger_uq/studies, run, spec/derived)."""

FIELD_TABLES: dict[str, set[str]] = {
    **{f: {"study"} for f in ("name", "kind", "title", "seed")},
    **{f: set() for f in ("path", "text", "sha256")},
    **{f: {"run"} for f in ("workers", "scheduler", "chunk_size")},
    "model": {"model"}, "user_soil": {"soil"}, "repose_deg": {"soil"}, "soil_base": {"soil"},
    "geometry": {"drill"}, "gamma": {"gamma"}, "inputs": {"inputs"}, "priors": {"priors"},
    "noise": {"noise"}, "sobol": {"sobol"}, "keep_samples": {"sobol"}, "pce": {"pce"},
    "domain_treatment": {"domain"},
    **{f: {"sweep"} for f in ("soils", "rpms", "gravities", "tolerances")},
    "speeds_mm_per_min": {"transients"}, "accuracy": {"tradeoffs"}, "quick": {"tradeoffs"},
    "calibration": {"data", "predict", "mcmc", "noise"},
    "plan": {"plan", "posterior"},
}
"""The tables a field is read from (written out here, independently of the metadata)."""

OLD_KIND_TABLES = {
    "uq": ("study", "model", "gamma", "inputs", "priors", "noise", "sobol", "pce", "domain",
           "soil", "drill", "run"),
    "sweep": ("study", "model", "gamma", "noise", "sweep", "soil", "drill", "run"),
    "transients": ("study", "model", "gamma", "noise", "sweep", "transients", "soil",
                   "drill", "run"),
    "breakdown": ("study", "model", "gamma", "inputs", "priors", "sobol", "domain", "sweep",
                  "soil", "drill", "run"),
    "tradeoffs": ("study", "tradeoffs", "run"),
    "calibration": ("study", "model", "inputs", "priors", "noise", "data", "predict", "mcmc",
                    "soil", "drill", "run"),
    "plan": ("study", "model", "inputs", "priors", "plan", "posterior", "soil", "drill", "run"),
}
"""KIND_TABLES as written out before the spec types (its order is in the messages)."""

MINIMAL_EXTRA: dict[str, dict] = {"calibration": {"data": {"path": "points.csv"}},
                                  "plan": {"plan": {"rpm": [100.0], "speed": [100.0],
                                                    "zeta_min": 0.5, "probability": 0.9}}}
"""What a minimal study file of a kind needs besides [study]."""


def minimal(kind: str, **tables) -> StudySpec:
    """The spec of a minimal study file of ``kind``."""
    data = {"study": {"name": "m", "kind": kind}, **MINIMAL_EXTRA.get(kind, {}), **tables}
    return parse_study(data, path="m.toml")


def _names(spec_type: type) -> set[str]:
    return {f.name for f in dataclasses.fields(spec_type)}


@pytest.mark.parametrize("kind", STUDY_KINDS)
def test_a_minimal_study_gives_its_kinds_spec_type(kind: str) -> None:
    spec = minimal(kind)
    assert type(spec) is SPEC_TYPES[kind]
    assert isinstance(spec, StudySpec) and isinstance(spec, StudyConfig)
    assert spec.kind == kind and spec.name == "m" and spec.path == "m.toml"


def test_every_kind_has_a_distinct_spec_type() -> None:
    assert set(SPEC_TYPES) == set(STUDY_KINDS)
    assert len(set(SPEC_TYPES.values())) == len(STUDY_KINDS)
    assert StudyConfig is StudySpec


@pytest.mark.parametrize("kind", STUDY_KINDS)
def test_a_spec_type_has_exactly_its_kinds_fields(kind: str) -> None:
    assert _names(SPEC_TYPES[kind]) == EXPECTED_FIELDS[kind]


@pytest.mark.parametrize("kind", STUDY_KINDS)
def test_a_spec_has_no_field_of_a_table_its_kind_does_not_read(kind: str) -> None:
    spec = minimal(kind)
    others = set().union(*EXPECTED_FIELDS.values()) - EXPECTED_FIELDS[kind]
    assert others, kind  # every kind lacks something another kind has
    present = sorted(name for name in others if hasattr(spec, name))
    assert not present, f"{kind}: {present}"


def test_a_sweep_spec_has_no_sobol_pce_or_accuracy() -> None:
    spec = minimal("sweep")
    assert isinstance(spec, SweepSpec)
    for name in ("sobol", "pce", "accuracy", "inputs", "priors", "gravities", "calibration"):
        assert not hasattr(spec, name), name
    assert spec.soils == ("I", "II") and spec.rpms == (80.0, 120.0, 160.0)


@pytest.mark.parametrize("kind", STUDY_KINDS)
def test_kind_tables_are_the_tables_of_the_spec_fields(kind: str) -> None:
    from_fields = set().union(*(FIELD_TABLES[f] for f in EXPECTED_FIELDS[kind]))
    assert set(KIND_TABLES[kind]) == from_fields
    assert KIND_TABLES[kind] == spec_tables(SPEC_TYPES[kind])
    assert KIND_TABLES[kind] == OLD_KIND_TABLES[kind]  # same order: same messages


@pytest.mark.parametrize("kind", STUDY_KINDS)
def test_the_field_metadata_names_the_tables_written_out_here(kind: str) -> None:
    for f in dataclasses.fields(SPEC_TYPES[kind]):
        assert set(f.metadata.get("tables", ())) == FIELD_TABLES[f.name], f.name


def test_table_order_lists_every_table_once() -> None:
    assert sorted(TABLE_ORDER) == sorted(_TABLES)
    assert len(set(TABLE_ORDER)) == len(TABLE_ORDER)


def test_the_scene_refusing_kinds_are_those_without_a_scene() -> None:
    without = {k for k, t in SPEC_TYPES.items() if not issubclass(t, SceneSpec)}
    assert without == set(SCENE_REFUSED) == {"tradeoffs"}
    assert {k for k, t in SPEC_TYPES.items() if issubclass(t, InputsSpec)} == {
        "uq", "breakdown", "calibration", "plan"}


def test_a_parsed_spec_holds_the_files_values() -> None:
    spec = minimal("breakdown", sweep={"soils": ["II"], "gravities": [1.62],
                                       "tolerances": [0.05]}, gamma={"values": [3.0, 2.0]},
                   run={"chunk_size": 7})
    assert (spec.soils, spec.gravities, spec.tolerances) == (("II",), (1.62,), (0.05,))
    assert spec.gamma == (2.0, 3.0) and spec.chunk_size == 7
    assert spec.preset_soils() == ("II",)
    tr = minimal("tradeoffs", tradeoffs={"accuracy": 0.01, "quick": True})
    assert (tr.accuracy, tr.quick) == (0.01, True)
    with pytest.raises(dataclasses.FrozenInstanceError):
        tr.quick = False  # type: ignore[misc]


@pytest.mark.parametrize(("kind", "soils"), [
    ("uq", ("II",)), ("calibration", ("II",)), ("breakdown", ("I", "II")),
    ("sweep", ()), ("transients", ()), ("tradeoffs", ()),
])
def test_only_the_kinds_with_priors_sample_soils(kind: str, soils: tuple[str, ...]) -> None:
    assert study_soils(minimal(kind)) == soils


@pytest.mark.parametrize("kind", ["sweep", "transients", "tradeoffs"])
def test_check_study_of_a_kind_without_priors_passes(kind: str) -> None:
    assert check_study(minimal(kind)) is None


def test_transients_solve_the_model_soil_and_the_swept_soils() -> None:
    spec = minimal("transients", model={"soil": "I"}, sweep={"soils": ["II", "I"]})
    assert spec.preset_soils() == ("I", "II")


@pytest.mark.parametrize(("kind", "key", "value", "valid"), [
    ("sweep", "gravities", [1.62], "soils, rpms"),
    ("sweep", "tolerances", [0.05], "soils, rpms"),
    ("transients", "rpms", [80.0], "soils"),
    ("breakdown", "rpms", [80.0], "soils, gravities, tolerances"),
])
def test_a_sweep_key_the_kind_does_not_read_is_refused(kind, key, value, valid) -> None:
    with pytest.raises(StudyError) as err:
        minimal(kind, sweep={key: value})
    assert str(err.value) == (f"m.toml: [sweep] {key}: not read by kind {kind!r}, it would be "
                              f"ignored (valid keys of [sweep] for {kind!r}: {valid})")


@pytest.mark.parametrize(("kind", "key", "value"), [
    ("sweep", "rpms", [80.0]), ("transients", "soils", ["I"]),
    ("breakdown", "gravities", [1.62]),
])
def test_a_sweep_key_the_kind_reads_is_kept(kind, key, value) -> None:
    spec = minimal(kind, sweep={key: value})
    assert getattr(spec, key) == tuple(value)
