"""Bad input to ``auger-uq run``: one line naming the file, the key and the valid range.

Property-based: hypothesis breaks a valid study file in one way at a time (malformed
TOML, unknown tables and keys, wrong types, out-of-range and inconsistent values,
missing keys) and every broken file must give exit status 2, exactly one line on
stderr that names the file and the key, no traceback, and no file written. Samples
that fail to evaluate are not bad input: a study whose prior box is partly outside
the model's domain completes and reports the counts.
"""

from __future__ import annotations

import ast
import contextlib
import io
import json
import math
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from auger_uq.cli import main
from auger_uq.model.params import SOIL_NAMES, Geometry
from auger_uq.run.pipeline import check_study, run_study
from auger_uq.spec.study_file import _TABLES, STUDY_KINDS, load_study
from auger_uq.uq import load_dataset

ROOT = Path(__file__).resolve().parents[1]

BASE: dict = {
    "study": {"name": "tiny", "kind": "uq", "title": "a tiny study", "seed": 3},
    "model": {"soil": "I", "friction": "constant", "gravity": 9.81, "rpm": 120.0,
              "depth": 1.0},
    "gamma": {"values": [2.0, 8.0]},
    "inputs": {"names": ["mu_s", "mu_0", "eta", "I_0"]},
    "priors": {"mu_0": {"dist": "uniform", "lower": 0.5, "upper": 0.6}},
    "noise": {"sigma": 0.1, "form": "multiplicative"},
    "sobol": {"n_base": 16, "replicates": 10, "conf_level": 0.95},
    "pce": {"method": "regression", "max_degree": 2, "n_samples": 0, "max_loo_error": 0.01},
    "domain": {"treatment": "truncate"},
    "run": {"workers": 0, "chunk_size": 64},
}

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


# --- TOML writing (tomllib only reads) ---------------------------------------------------

def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_dumps(data: dict) -> str:
    lines: list[str] = []
    for table, body in data.items():
        if not isinstance(body, dict):
            lines.insert(0, f"{table} = {toml_value(body)}")  # top-level keys come first
            continue
        plain = {k: v for k, v in body.items() if not (table == "priors" and isinstance(v, dict))}
        lines.append(f"[{table}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in plain.items()]
        if table == "priors":
            for name, sub in body.items():
                if isinstance(sub, dict):
                    lines.append(f"[priors.{name}]")
                    lines += [f"{k} = {toml_value(v)}" for k, v in sub.items()]
    return "\n".join(lines) + "\n"


def copy_base() -> dict:
    return json.loads(json.dumps(BASE))


# --- running the CLI in-process ----------------------------------------------------------

def run_cli(content: str | bytes | None, *, out: str | None = None, name: str = "study.toml",
            extra: tuple[str, ...] = ()):
    """Write the study (None: no file), run ``auger-uq run`` on it; (status, stderr, path, out)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        if isinstance(content, str):
            path.write_text(content)
        elif isinstance(content, bytes):
            path.write_bytes(content)
        out_dir = Path(out) if out else Path(tmp) / "out"
        err, std = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
            rc = main(["run", str(path), "--out", str(out_dir), "--no-progress", *extra])
        written = [p for p in out_dir.rglob("*") if p.is_file()] if out_dir.is_dir() else []
        return rc, err.getvalue(), str(path), written


def assert_bad(content, *needles: str, **kw) -> str:
    rc, err, path, written = run_cli(content, **kw)
    assert rc == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("auger-uq run: error: ")
    assert "Traceback" not in err
    assert path in line, line  # names the file
    for needle in needles:
        assert needle in line, (needle, line)
    assert written == []  # no partial results
    return line


# --- strategies ----------------------------------------------------------------------------

words = st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True)
texts = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=12)
ints = st.integers(-(2**62), 2**62)
floats = st.floats(allow_nan=False, allow_infinity=False, width=64)
SCALAR_TABLES = [t for t in _TABLES if t != "priors"]

WRONG_TYPE = {
    str: st.one_of(ints, floats, st.booleans(), st.lists(ints, max_size=2)),
    int: st.one_of(texts, floats, st.booleans(), st.lists(ints, max_size=2),
                   st.just({"a": 1})),
    float: st.one_of(texts, st.booleans(), st.lists(floats, max_size=2), st.just({"a": 1.0})),
    bool: st.one_of(ints, texts, floats),
    list: st.one_of(texts, ints, floats, st.booleans()),
    dict: st.one_of(texts, ints, floats, st.booleans(), st.lists(ints, max_size=2)),
}


def _not_power_of_two(n: int) -> bool:
    return n < 2 or n & (n - 1) != 0


OUT_OF_RANGE: dict[tuple[str, str], st.SearchStrategy] = {
    ("study", "name"): texts.filter(lambda s: not s.isidentifier()),
    ("study", "kind"): texts.filter(lambda s: s not in STUDY_KINDS),
    ("study", "seed"): st.integers(-(2**62), -1),
    ("model", "soil"): texts.filter(lambda s: s not in SOIL_NAMES),
    ("model", "soils"): st.one_of(st.just([]), st.just(["I", "I"]),
                                  st.lists(texts.filter(lambda s: s not in SOIL_NAMES),
                                           min_size=1, max_size=2)),
    ("model", "friction"): texts.filter(lambda s: s not in ("mu_i", "constant")),
    ("model", "gravity"): st.floats(max_value=0.0, allow_infinity=False),
    ("model", "rpm"): st.floats(max_value=0.0, allow_infinity=False),
    ("model", "depth"): st.one_of(st.floats(max_value=0.0, allow_infinity=False),
                                  st.floats(min_value=10.0, exclude_min=True,
                                            allow_infinity=False)),
    ("gamma", "values"): st.one_of(st.just([]), st.lists(st.floats(max_value=1.0,
                                   allow_infinity=False), min_size=1, max_size=3)),
    ("inputs", "names"): st.one_of(st.just([]), st.just(["mu_s", "mu_s"]),
                                   st.lists(st.sampled_from(["psi", "repose_deg", "zeta", "gamma"]),
                                            min_size=1, max_size=2)),
    ("noise", "sigma"): st.one_of(st.floats(max_value=0.0, exclude_max=True,
                                            allow_infinity=False),
                                  st.floats(min_value=1.0, exclude_min=True,
                                            allow_infinity=False)),
    ("noise", "form"): texts.filter(lambda s: s not in ("multiplicative", "additive")),
    ("sobol", "n_base"): st.one_of(st.integers(-(2**40), 2**16).filter(_not_power_of_two),
                                   st.just(2**17), st.just(2**30)),
    ("sobol", "replicates"): st.one_of(st.integers(-(2**40), 9), st.integers(1001, 2**40)),
    ("sobol", "target_half_width"): st.one_of(st.floats(max_value=0.0, allow_infinity=False),
                                              st.floats(min_value=1.0, allow_infinity=False)),
    ("sobol", "max_replicates"): st.one_of(st.integers(-(2**40), 9), st.integers(10001, 2**40)),
    ("sobol", "surrogate_n_base"): st.one_of(st.integers(-(2**40), 63), st.just(100),
                                             st.just(2**17)),
    ("sobol", "surrogate_replicates"): st.one_of(st.integers(-(2**40), 9),
                                                 st.integers(1001, 2**40)),
    ("sobol", "conf_level"): st.one_of(st.floats(max_value=0.0, allow_infinity=False),
                                       st.floats(min_value=1.0, allow_infinity=False)),
    ("pce", "method"): texts.filter(lambda s: s not in ("regression", "projection")),
    ("pce", "max_degree"): st.one_of(st.integers(-(2**40), 0), st.integers(13, 2**40)),
    ("pce", "n_samples"): st.one_of(st.integers(-(2**40), -1), st.just(1),
                                    st.integers(3, 2**20).filter(_not_power_of_two)),
    ("pce", "max_loo_error"): st.one_of(st.floats(max_value=0.0, allow_infinity=False),
                                        st.floats(min_value=1.0, allow_infinity=False)),
    ("domain", "treatment"): texts.filter(lambda s: s != "truncate"),
    ("run", "workers"): st.one_of(st.integers(-(2**40), -1), st.integers(257, 2**40)),
    ("run", "chunk_size"): st.one_of(st.integers(-(2**40), 0), st.integers(100001, 2**40)),
}


@st.composite
def scalar_key(draw) -> tuple[str, str]:
    table = draw(st.sampled_from(SCALAR_TABLES))
    key = draw(st.sampled_from(sorted(_TABLES[table])))
    return table, key


# --- the properties ------------------------------------------------------------------------

def test_the_base_study_is_valid(tmp_path) -> None:
    path = tmp_path / "ok.toml"
    path.write_text(toml_dumps(BASE))
    check_study(load_study(path))


@SETTINGS
@given(data=st.data())
def test_unknown_table_or_key(data) -> None:
    study = copy_base()
    if data.draw(st.booleans(), label="table?"):
        name = data.draw(words.filter(lambda w: w not in _TABLES), label="table")
        study[name] = {"x": 1}
        assert_bad(toml_dumps(study), f"[{name}]: unknown table", "valid: study, model")
    else:
        table = data.draw(st.sampled_from(SCALAR_TABLES), label="in table")
        key = data.draw(words.filter(lambda w: w not in _TABLES[table]), label="key")
        study.setdefault(table, {})[key] = data.draw(st.one_of(ints, texts, floats))
        assert_bad(toml_dumps(study), f"[{table}] {key}: unknown key", "valid: ")


@SETTINGS
@given(data=st.data(), where=scalar_key())
def test_wrong_type(data, where) -> None:
    table, key = where
    typ = _TABLES[table][key][0]
    study = copy_base()
    if table == "gamma":
        study["gamma"] = {"min": 2.0, "max": 8.0, "n": 3} if key != "values" else {}
    study.setdefault(table, {})[key] = data.draw(WRONG_TYPE[typ], label="value")
    assert_bad(toml_dumps(study), f"[{table}] {key}: must be")


@SETTINGS
@given(data=st.data(), where=st.sampled_from(sorted(OUT_OF_RANGE)))
def test_out_of_range(data, where) -> None:
    table, key = where
    study = copy_base()
    if table == "gamma" and key != "values":
        study["gamma"] = {"min": 2.0, "max": 8.0, "n": 3}
    study.setdefault(table, {})[key] = data.draw(OUT_OF_RANGE[where], label="value")
    line = assert_bad(toml_dumps(study), f"[{table}] {key}: must be")
    assert "got " in line  # and says what it got


@SETTINGS
@given(table=st.sampled_from(list(_TABLES)),
       value=st.one_of(ints, texts, floats, st.booleans(), st.lists(ints, max_size=2)))
def test_a_table_that_is_not_a_table(table, value) -> None:
    study = copy_base()
    study[table] = value
    assert_bad(toml_dumps(study), f"[{table}] must be a table")


@SETTINGS
@given(lo=st.floats(1.0001, 1e6), hi=st.floats(1.0001, 1e6), n=st.integers(2, 1000))
def test_gamma_max_not_above_min(lo, hi, n) -> None:
    assume(hi <= lo)
    study = copy_base()
    study["gamma"] = {"min": lo, "max": hi, "n": n}
    assert_bad(toml_dumps(study), "[gamma] max: must be > min")


@SETTINGS
@given(key=st.sampled_from(["min", "max", "n", "spacing"]))
def test_gamma_values_with_a_grid_key(key) -> None:
    study = copy_base()
    study["gamma"][key] = "log" if key == "spacing" else 4
    assert_bad(toml_dumps(study), f"[gamma] {key}: not allowed with 'values'")


@SETTINGS
@given(missing=st.sampled_from(["name", "kind"]))
def test_missing_required_key(missing) -> None:
    study = copy_base()
    del study["study"][missing]
    assert_bad(toml_dumps(study), f"[study] {missing}: missing")


GROOVE_DEPTH = Geometry().groove_depth  # 0.002 m up to rounding: the upper limit of eta

PRIOR_CASES = st.one_of(
    # lower >= upper
    st.tuples(st.just("mu_0"), st.floats(0.1, 1.0).flatmap(
        lambda lo: st.floats(0.01, lo).map(lambda hi: {"dist": "uniform", "lower": lo,
                                                         "upper": hi})),
              st.just("upper: must be greater than lower")),
    # support outside the valid range of the input (for Soil-I)
    st.tuples(st.just("eta"), st.floats(GROOVE_DEPTH, 1.0).map(
        lambda hi: {"dist": "uniform", "lower": 1e-4, "upper": hi, "nominal": 1.5e-4}),
              st.just("must lie in (0, 0.002) m")),
    st.tuples(st.just("mu_s"), st.floats(0.8, 5.0, exclude_min=True).map(
        lambda hi: {"dist": "uniform", "lower": 0.7, "upper": hi, "nominal": 0.75}),
              st.just("must lie in (0, 0.8]")),
    st.tuples(st.just("I_0"), st.floats(-10.0, 0.0).map(
        lambda lo: {"dist": "uniform", "lower": lo, "upper": 0.5, "nominal": 0.4}),
              st.just("must lie in (0, inf)")),
    st.tuples(st.just("mu_0"), st.just({"dist": "normal", "mu": 0.57, "sigma": 0.01}),
              st.just("must lie in (0, inf)")),
    # nominal outside the support
    st.tuples(st.just("mu_0"), st.one_of(st.floats(-5, 0.49), st.floats(0.61, 5)).map(
        lambda x: {"dist": "uniform", "lower": 0.5, "upper": 0.6, "nominal": x}),
              st.just("nominal: must lie in the support")),
    # unknown distribution, unknown and missing keys, wrong types
    st.tuples(st.just("mu_0"), words.filter(lambda w: w not in (
        "uniform", "normal", "truncated_normal", "log_uniform", "log_normal", "tan_uniform"))
        .map(lambda w: {"dist": w, "lower": 0.5, "upper": 0.6}), st.just("dist: ")),
    st.tuples(st.just("mu_0"), words.filter(lambda w: w not in ("lower", "upper", "dist",
                                                                "nominal"))
              .map(lambda w: {"dist": "uniform", "lower": 0.5, "upper": 0.6, w: 1}),
              st.just("unknown key")),
    st.tuples(st.just("mu_0"), st.just({"dist": "uniform", "lower": 0.5}),
              st.just("upper: missing key")),
    st.tuples(st.just("mu_0"), texts.map(lambda s: {"dist": "uniform", "lower": s,
                                                     "upper": 0.6}),
              st.just("lower")),
    st.tuples(st.just("mu_0"), st.one_of(ints, texts, st.lists(ints, max_size=2)),
              st.just("[priors] mu_0: must be a table")),
)


@SETTINGS
@given(case=PRIOR_CASES)
def test_bad_priors(case) -> None:
    name, table, needle = case
    study = copy_base()
    study["priors"] = {name: table}
    line = assert_bad(toml_dumps(study), needle)
    assert f"[priors.{name}]" in line or f"[priors] {name}" in line


def test_priors_of_an_input_the_study_does_not_have() -> None:
    study = copy_base()
    study["inputs"]["names"] = ["mu_s", "I_0"]
    assert_bad(toml_dumps(study), "[priors] mu_0: not an uncertain input",
               "valid: mu_s, I_0")


FRAGMENTS = ["[study", "name = ", "= 1", "x = 'open", "[[", "a = [1, 2", "seed = 4",
             "[model]", "x = 1 2", '"unterminated = 1', "values = [2.0,, 3.0]", "k = 1979-13-45",
             "x = tru", "[gamma.values]", "a.b = 1\na = 2"]


@SETTINGS
@given(fragment=st.one_of(st.sampled_from(FRAGMENTS), texts), where=st.integers(0, 60))
def test_malformed_toml(fragment, where) -> None:
    lines = toml_dumps(BASE).splitlines()
    lines.insert(where % (len(lines) + 1), fragment)
    text = "\n".join(lines) + "\n"
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        pass
    else:
        assume(False)  # still valid TOML: another test's business
    assert_bad(text, "malformed TOML (")


@SETTINGS
@given(junk=st.binary(min_size=1, max_size=8), where=st.integers(0, 400))
def test_not_utf8(junk, where) -> None:
    raw = toml_dumps(BASE).encode()
    raw = raw[:where] + junk + raw[where:]
    try:
        raw.decode("utf-8")
    except UnicodeDecodeError:
        pass
    else:
        assume(False)
    assert_bad(raw, "not UTF-8")


def test_missing_or_unreadable_study_file() -> None:
    assert_bad(None, "study file not found")
    with tempfile.TemporaryDirectory() as tmp:  # a directory where the file should be
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            rc = main(["run", tmp, "--out", str(Path(tmp) / "out")])
        assert rc == 2 and err.getvalue().count("\n") == 1
        assert "cannot read study file" in err.getvalue() and tmp in err.getvalue()


def test_output_directory_that_cannot_be_written(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out in (blocker / "sub", blocker, Path("/proc/auger_uq_out")):
        rc, err, _, _ = run_cli(toml_dumps(BASE), out=str(out))
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert f"--out: cannot write to {out}: " in err
    assert blocker.read_text() == ""


@pytest.mark.parametrize(("extra", "needle"), [
    (("--workers", "-1"), "--workers: must be an integer in [0, 256], got -1"),
    (("--workers", "300"), "--workers: must be an integer in [0, 256], got 300"),
    (("--chunk-size", "0"), "--chunk-size: must be an integer in [1, 100000], got 0"),
    (("--scheduler", ""), "--scheduler: must be a dask.distributed scheduler address"),
    (("--scheduler", "nonsense"), "--scheduler: missing port number"),
    (("--scheduler", "foo://x:1"), "--scheduler: unknown address scheme"),
])
def test_bad_backend_options(extra, needle) -> None:
    rc, err, _, written = run_cli(toml_dumps(BASE), extra=extra)
    assert rc == 2 and len(err.splitlines()) == 1 and needle in err, err
    assert written == []


def test_unreachable_scheduler_in_the_study_file() -> None:
    import dask
    import distributed  # noqa: F401 - its config must be loaded before the set() below,
    # or leaving the block removes every distributed.* key for the rest of the session

    study = copy_base()
    study["run"]["scheduler"] = "tcp://127.0.0.1:9"  # the discard port: nobody listens
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        line = assert_bad(toml_dumps(study), "[run] scheduler: cannot connect to "
                          "'tcp://127.0.0.1:9'")
    assert "Traceback" not in line


def test_cli_subprocess_prints_no_traceback(tmp_path) -> None:
    """The real command, for one case of each family (the in-process runs cover the rest)."""
    cases = {"bad.toml": "[study]\nname='x'\nkind='uq'\n[pce]\nn_samples=3\n",
             "prior.toml": "[study]\nname='x'\nkind='uq'\n[priors.eta]\ndist='uniform'\n"
                           "lower=0.0\nupper=0.001\n",
             "m.toml": "[study\n"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        r = subprocess.run([sys.executable, "-m", "auger_uq.cli", "run", str(tmp_path / name),
                            "--out", str(tmp_path / "out")], capture_output=True, text=True,
                           cwd=ROOT)
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.splitlines()) == 1 and str(tmp_path / name) in r.stderr
    assert not (tmp_path / "out").exists()


# --- failed samples are data, not bad input ------------------------------------------------

SOIL_II = """
[study]
name = "soil_II_box"
kind = "uq"
seed = 5
[model]
soil = "II"
friction = "constant"
[gamma]
values = [2.0, 8.0, 32.0]
[sobol]
n_base = 16
replicates = 10
[pce]
max_degree = 2
"""


def test_prior_box_partly_outside_the_domain_completes_and_reports_counts(tmp_path) -> None:
    """Soil-II's default priors reach beyond the domain (MODEL_NOTES): the study samples the
    prior conditioned on the domain, so no solve fails, and it says how much it excluded."""
    path = tmp_path / "s.toml"
    path.write_text(SOIL_II)
    summary = run_study(load_study(path), tmp_path / "out", progress=False)
    ds = load_dataset(tmp_path / "out" / "soil_II_box.nc")
    status = ds.sobol_status.values
    assert np.all(status == 0) and int(ds.n_failed.sum()) == 0
    # every row lies inside the domain, and the excluded mass is MODEL_NOTES' 17.6 %
    from auger_uq.scenario.zeta_model import DomainPredicate

    inputs = [str(p) for p in ds.parameter_model.values]
    assert np.all(DomainPredicate(tuple(inputs), "II")(ds.sobol_design.values))
    assert float(ds.excluded_fraction[0]) == pytest.approx(0.176, abs=0.006)
    assert summary["excluded_fraction"] == pytest.approx(float(ds.excluded_fraction[0]),
                                                         abs=1e-4)
    # eta pushes samples out most (MODEL_NOTES: "eta drives it")
    v = ds.validity_ST.isel(gamma=0)
    assert str(v.idxmax("parameter").values) == "eta"
    assert np.isfinite(ds.shapley.sel(uq_method="sobol").values).all()
    assert "flag_meanings" in ds.sobol_status.attrs


@pytest.mark.parametrize(("line", "needle"), [
    ("method = 'lars'", "[pce] method: must be one of ('regression', 'projection'), got 'lars'"),
    ("max_loo_error = 1.5", "[pce] max_loo_error: must be in (0, 1), got 1.5"),
    ("max_loo_error = 0.0", "[pce] max_loo_error: must be in (0, 1), got 0.0"),
    ("n_samples = 96", "[pce] n_samples: must be 0 (automatic: twice the number of terms) or "
                       "a power of two >= 2, got 96"),
    ("n_samples = -4", "[pce] n_samples: must be 0"),
])
def test_pce_table_is_checked_by_the_engines_own_rules(line, needle) -> None:
    """[pce] values are refused by PCESettings' checks at load time, one line naming the key."""
    assert_bad(f"[study]\nname='x'\nkind='uq'\n[pce]\n{line}\n", needle)
    # the engine refuses the same values through its own API
    from auger_uq.spec.study_file import PCEConfig

    key, value = (p.strip() for p in line.split("="))
    with pytest.raises(ValueError, match=key if key != "n_samples" else "n_samples"):
        PCEConfig(**{key: ast.literal_eval(value)}).settings()


@pytest.mark.parametrize(("kind", "table"), [
    ("sweep", "sobol"), ("sweep", "pce"), ("transients", "inputs"), ("tradeoffs", "model"),
    ("calibration", "sobol"), ("breakdown", "pce"), ("uq", "mcmc"),
])
def test_a_table_the_kind_does_not_read_is_refused(kind, table) -> None:
    """A table the kind would ignore is an error naming it and the kind's tables."""
    from auger_uq.spec.study_file import KIND_TABLES

    line = assert_bad(f"[study]\nname='x'\nkind='{kind}'\n[{table}]\n",
                      f"[{table}]: not read by kind '{kind}', it would be ignored "
                      f"(valid tables of '{kind}': {', '.join(KIND_TABLES[kind])})")
    assert table not in KIND_TABLES[kind] and "Traceback" not in line


def test_every_table_is_read_by_some_kind() -> None:
    from auger_uq.spec.study_file import KIND_TABLES

    assert set().union(*KIND_TABLES.values()) == set(_TABLES)
