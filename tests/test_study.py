"""Study files, the runner and the CLI's `run`: outputs, provenance, bad input."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq.run.pipeline import run_study
from auger_uq.spec.study_file import StudyError, load_study, parse_study
from auger_uq.testing import tiny_study_text
from auger_uq.uq import load_dataset

ROOT = Path(__file__).resolve().parents[1]

TINY = tiny_study_text()


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "auger_uq.cli", *args], capture_output=True,
                          text=True, cwd=ROOT)


def test_every_committed_study_file_is_valid() -> None:
    files = sorted((ROOT / "studies").glob("*.toml"))
    assert files, "no study files"
    for f in files:
        cfg = load_study(f)
        assert cfg.name == f.stem
        assert cfg.sha256 == hashlib.sha256(f.read_bytes()).hexdigest()


def test_committed_results_come_from_the_committed_study_files() -> None:
    """Every results/NAME.nc records the sha256 of the study file it was run from."""
    datasets = sorted((ROOT / "results").glob("*.nc"))
    assert datasets, "no committed results"
    for nc in datasets:
        study = ROOT / "studies" / f"{nc.stem}.toml"
        assert study.exists(), f"{nc.name} has no study file"
        recorded = load_dataset(nc).attrs["study_sha256"]
        assert recorded == hashlib.sha256(study.read_bytes()).hexdigest(), nc.name


def test_tiny_uq_study_writes_a_reproducible_dataset(tmp_path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    cfg = load_study(path)
    s1 = run_study(cfg, tmp_path / "a", progress=False)
    s2 = run_study(cfg, tmp_path / "b", progress=False)
    a = load_dataset(tmp_path / "a" / "tiny.nc")
    b = load_dataset(tmp_path / "b" / "tiny.nc")
    xr.testing.assert_identical(a, b)  # same seed -> bit-identical
    assert a.attrs["study_sha256"] == hashlib.sha256(TINY.encode()).hexdigest()
    assert a.attrs["study_text"] == TINY and a.attrs["seed"] == 3
    assert a.attrs["Conventions"] == "CF-1.10"
    for f in ("report.md", "summary.json", "indices.png", "shapley_stacked.png",
              "zeta_bands.png", "domain_map.png"):
        assert (tmp_path / "a" / "tiny" / f).stat().st_size > 0
    assert (tmp_path / "a" / "README.md").read_text().count("## tiny") == 1
    report = (tmp_path / "a" / "tiny" / "report.md").read_text()
    figures = report.split("## Figures", 1)[1].strip().splitlines()
    assert [line.split("`")[1] for line in figures] == [Path(f).name for f in s1["figures"]]
    assert any(f.startswith("- `indices.png`: Full first-order S1, independent total ST")
               for f in figures)
    # Soil-I's default box lies inside the domain (MODEL_NOTES): nothing excluded, the
    # inputs stay independent (scrambled Sobol' replicates, SALib's S1/ST).
    assert int(a.n_failed.sum()) == 0 and s1["excluded_fraction"] == 0.0
    assert "independent" in a.attrs["target"]
    # The subset design of 4 inputs + noise: 2^5 rows per base sample, 10 replicates of 16;
    # rows differing only in the noise share a solve: 2^4 solves per base sample and gamma.
    assert int(a.n_evaluations.sel(uq_method="sobol")) == 10 * 16 * 2**5
    assert int(a.n_solves.sel(uq_method="sobol")) == 10 * 16 * 2**4 * 2
    assert s1["model_only"]["ranking"] == s2["model_only"]["ranking"]
    # zeta at the nominal inputs is the deterministic solver's.
    from auger_uq.model.batch import solve_batch

    ref = solve_batch([2.0, 8.0], soil="I", friction="constant").zeta
    np.testing.assert_array_equal(a.zeta_nominal.values, ref)


def test_keep_samples_false_leaves_out_only_the_saltelli_samples(tmp_path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    lean_path = tmp_path / "lean" / "tiny.toml"
    lean_path.parent.mkdir()
    lean_path.write_text(TINY.replace("replicates = 10\n",
                                      "replicates = 10\nkeep_samples = false\n"))
    run_study(load_study(path), tmp_path / "a", progress=False)
    run_study(load_study(lean_path), tmp_path / "b", progress=False)
    full = load_dataset(tmp_path / "a" / "tiny.nc")
    lean = load_dataset(tmp_path / "b" / "tiny.nc")
    dropped = {"sobol_design", "sobol_zeta", "sobol_status"}
    assert set(full.data_vars) - set(lean.data_vars) == dropped
    assert "sobol_samples" in lean.attrs and "sobol_samples" not in full.attrs
    for name in ("S1", "ST", "ST_conf", "shapley", "zeta_quantile", "n_failed"):  # same
        xr.testing.assert_equal(full[name], lean[name])
    assert (tmp_path / "b" / "tiny" / "report.md").stat().st_size > 0


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[study]\nname='x'\nkind='uq'\n[sobol]\nn_base=100\n", "n_base: must be a power of two"),
        ("[study]\nname='x'\nkind='uq'\n[model]\nsoil='III'\n", "soil: must be one of"),
        ("[study]\nname='x'\nkind='uq'\n[model]\ncolour='red'\n", "colour: unknown key"),
        ("[study]\nname='x'\nkind='nope'\n", "kind: must be one of"),
        ("[study]\nname='x'\nkind='uq'\n[gamma]\nvalues=[0.5, 2]\n", "values: must be"),
        ("[study]\nname='x'\nkind='uq'\n[gamma]\nmin=5\nmax=2\nn=4\n", "max: must be > min"),
        ("[study]\nkind='uq'\n", "name: missing"),
        ("[study]\nname='x'\nkind='uq'\n[extra]\n", "[extra]: unknown table"),
        ("[study]\nname='x'\nkind='uq'\n[model]\ngravity=-1\n", "gravity: must be in [0.1, 100]"),
        ("[study]\nname='x'\nkind='uq'\n[model]\nrpm='fast'\n", "rpm: must be in [1, 1000]"),
        ("[study]\nname='x'\nkind='uq'\n[sobol]\nmax_replicates=100\n",
         "[sobol] target_half_width: required with max_replicates"),
        ("[study]\nname='x'\nkind='uq'\n[sobol]\nreplicates=20\ntarget_half_width=0.02\n"
         "max_replicates=15\n", "[sobol] max_replicates: must be an int >= replicates = 20"),
        ("[study]\nname='x'\nkind='uq'\n[sobol]\ntarget_half_width=2\n",
         "[sobol] target_half_width: must be in [1e-06, 1)"),
        ("[study]\nname='x'\nkind='uq'\n[sobol]\nreplicates=5\n",
         "[sobol] replicates: must be an integer in [10, 1000]"),
        ("[study]\nname='x'\nkind='uq'\n[sobol]\nn_base=2097152\n",
         "[sobol] n_base: must be a power of two in [2, 2^16]"),
        ("[study]\nname='x'\nkind='uq'\n[domain]\ntreatment='complete_blocks'\n",
         "complete_blocks was removed"),
    ],
)
def test_bad_study_files_name_the_key(text: str, needle: str) -> None:
    import tomllib

    with pytest.raises(StudyError) as err:
        parse_study(tomllib.loads(text), path="bad.toml")
    msg = str(err.value)
    assert needle in msg and msg.startswith("bad.toml: ") and "\n" not in msg


def test_cli_run_bad_file_is_one_line_exit_2(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\nname = 'bad'\nkind = 'uq'\n[sobol]\nn_base = 3\n")
    for args in (("run", str(bad)), ("run", str(tmp_path / "missing.toml")),
                 ("run", str(bad).replace(".toml", ".tom"))):
        r = _cli(*args, "--out", str(tmp_path / "out"))
        assert r.returncode == 2
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    malformed = tmp_path / "m.toml"
    malformed.write_text("[study\nname=")
    r = _cli("run", str(malformed), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "malformed TOML" in r.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").glob("*.nc"))


def test_cli_run_unwritable_output(tmp_path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = _cli("run", str(path), "--out", str(blocker / "sub"))
    assert r.returncode == 2 and "cannot write" in r.stderr
    assert "Traceback" not in r.stderr


def test_gamma_break_interpolates_the_first_crossing() -> None:
    from auger_uq.studies.breakdown import gamma_break

    gamma = np.geomspace(2.0, 200.0, 41)
    gap = np.vstack([1e-3 * (gamma / 2.0), np.full(gamma.size, 1e-4)])
    value, censored = gamma_break(gamma, gap, tol=0.05)
    # 1e-3 gamma / 2 is linear in gamma: crossing at gamma = 100, log-linear interpolation
    # between grid points 1.12x apart errs by < 0.2 %.
    assert value[0] == pytest.approx(100.0, rel=2e-3) and not censored[0]
    assert censored[1] and value[1] == gamma[-1]


def test_tiny_breakdown_study(tmp_path) -> None:
    path = tmp_path / "bd.toml"
    path.write_text("[study]\nname='bd'\nkind='breakdown'\nseed=1\n[model]\nfriction='constant'\n"
                    "[gamma]\nmin=2\nmax=120\nn=10\n[sobol]\nn_base=16\nreplicates=10\n"
                    "[sweep]\nsoils=['I']\ngravities=[9.81]\ntolerances=[0.01]\n")
    summary = run_study(load_study(path), tmp_path, progress=False)
    ds = load_dataset(tmp_path / "bd.nc")
    key = "Soil-I g=9.81 tol=0.01"
    nominal = float(ds.gamma_break_nominal.sel(soil="I", gravity=9.81, tol=0.01))
    assert summary["gamma_break"][key]["nominal"] == pytest.approx(nominal, abs=0.01)
    # Soil-I leaves its line late (MODEL_NOTES: around gamma 50); the sweep study measured
    # the first grid gamma beyond tol = 0.01 at 50.3 (mu(I)); constant mu is close.
    assert 25.0 < nominal < 80.0
    q = ds.gamma_break_quantile.sel(soil="I", gravity=9.81, tol=0.01).values
    assert q[0] <= q[1] <= q[2]
    assert int(ds.n_failed.sum()) == 0
    report = (tmp_path / "bd" / "report.md").read_text()
    assert "- `breakdown.png`: |zeta - zeta_s| against gamma" in report


def test_every_figure_of_the_committed_results_has_a_caption() -> None:
    """The Figures section of every kind's report captions each figure it lists."""
    import json

    from auger_uq.outputs.report import FIGURE_CAPTIONS, figures_section

    names = []
    for summary in sorted((ROOT / "results").glob("*/summary.json")):
        s = json.loads(summary.read_text())
        names += s.get("figures", [])
    stems = {Path(n).stem.partition("_soil_")[0] for n in names}
    assert {"zeta_gamma", "unify", "profiles", "breakdown", "indices", "corner",
            "ladder"} <= stems
    assert stems <= set(FIGURE_CAPTIONS), stems - set(FIGURE_CAPTIONS)
    lines = figures_section(names)
    assert lines[0] == "## Figures" and len(lines) == len(names) + 3
    assert "- `zeta_bands_soil_II.png`: zeta(gamma): 5-95 % band" in "\n".join(lines)
    assert not any("(no caption registered)" in line for line in lines)
    assert "(no caption registered)" in figures_section(["x/new_figure.png"])[2]


def test_grown_replicates_are_reported_per_gamma(tmp_path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.replace("replicates = 10\n", "replicates = 10\n"
                                 "target_half_width = 0.05\nmax_replicates = 40\n"))
    summary = run_study(load_study(path), tmp_path / "out", progress=False)
    ds = load_dataset(tmp_path / "out" / "tiny.nc")
    reps = ds.sobol_replicates.values
    half = np.maximum.reduce([ds[f"{k}_conf"].sel(uq_method="sobol").max(
        ("with_noise", "parameter")).values for k in ("S1", "ST", "shapley")])
    # every gamma either meets the target or stopped at the cap
    assert np.all((half <= 0.05) | (reps == 40)) and np.all(reps >= 10)
    assert summary["replicates"] == reps.tolist() and summary["target_half_width"] == 0.05
    report = (tmp_path / "out" / "tiny" / "report.md").read_text()
    assert ("16 base samples per replicate; replicates are added per gamma until every "
            "half-width is at most 0.05") in report
    cost = report.split("## Cost")[1]
    for g, r in zip(ds.gamma.values, reps, strict=True):  # the row of each gamma, by label
        assert f"\n| {g:.3g} | {r} |" in cost, (g, r)


def test_results_readme_states_the_committed_findings_in_sentences(tmp_path) -> None:
    """Rebuilt from the committed summaries: bands in gamma order, no raw mappings."""
    import json
    import shutil

    from auger_uq.outputs.report import write_results_readme

    for summary in (ROOT / "results").glob("*/summary.json"):
        (tmp_path / summary.parent.name).mkdir()
        shutil.copy(summary, tmp_path / summary.parent.name / "summary.json")
    text = write_results_readme(tmp_path).read_text()
    assert "{'" not in text and '{"' not in text
    lines = text.splitlines()
    ranks = [line for line in lines if line.lstrip().startswith("- gamma ")
             and (" > " in line or " ~ " in line)]
    assert ranks, "no Shapley rankings in the results README"
    breakdown = json.loads((ROOT / "results/steady_breakdown/summary.json").read_text())
    key = "Soil-II g=9.81 tol=0.1"
    v = breakdown["gamma_break"][key]
    assert f"- {key}: gamma_break median {v['median']} (90 % {v['q05']}-{v['q95']})" in text
    assert "depth [m] to stay within tol at gamma 2: " in text
    assert "fastest run with |zeta error| <= 1e-6: batch " in text


def test_the_unify_figure_clips_no_point() -> None:
    """Every finite (zeta_s, zeta) point of fig. unify, and the fixed point (1, 1), lies within
    its axes (the fixed limits hid the points with zeta_s < -0.6 before)."""
    import xarray as xr

    from auger_uq.outputs.plots import unify_limits, unify_points

    ds = xr.load_dataset(ROOT / "results" / "paper_zeta_gamma.nc")
    points = unify_points(ds)
    (x_lo, x_hi), (y_lo, y_hi) = unify_limits(points)
    n = 0
    for x, y in points.values():
        ok = np.isfinite(x) & np.isfinite(y)
        n += int(ok.sum())
        assert np.all((x_lo <= x[ok]) & (x[ok] <= x_hi) & (y_lo <= y[ok]) & (y[ok] <= y_hi))
    assert n == sum(x.size for x, _ in points.values()) > 0
    assert x_lo < float(min(x.min() for x, _ in points.values())) and x_hi >= 1.0 and y_hi >= 1.0
    old_hidden = sum(int((x < -0.6).sum()) for x, _ in points.values())
    assert old_hidden > 0  # the case the fixed limits got wrong is in the data


def test_the_results_readme_copies_every_committed_benchmark_output(tmp_path) -> None:
    """Beside the repository's results/, the README ends with each benchmark output whole
    under the command that wrote it (a file without its command is left out); another
    output directory gets no Benchmarks section. The committed README holds every committed
    output, line for line."""
    from auger_uq.outputs.report import benchmark_outputs, write_results_readme

    for out in ("results", "runs"):
        (tmp_path / out / "s").mkdir(parents=True)
        (tmp_path / out / "s" / "summary.json").write_text('{"study": "s", "kind": "x"}')
    bench = tmp_path / "benchmarks" / "results"
    bench.mkdir(parents=True)
    (bench / "a.txt").write_text("$ python benchmarks/a.py --n 3\nmedian 1.5 s; ratio 2.0x\n")
    (bench / "b.txt").write_text("no command line\nratio 9.9x\n")
    text = write_results_readme(tmp_path / "results").read_text()
    section = text.split("## Benchmarks")[1]
    assert "### `python benchmarks/a.py --n 3`" in section
    assert "median 1.5 s; ratio 2.0x" in section and "9.9x" not in text
    assert "## Benchmarks" not in write_results_readme(tmp_path / "runs").read_text()
    committed = benchmark_outputs(ROOT / "results")
    names = sorted(p.name for p in (ROOT / "benchmarks" / "results").glob("*.txt"))
    assert [name for name, _, _ in committed] == names  # every file starts with its command
    readme = (ROOT / "results" / "README.md").read_text()
    for _, command, body in committed:
        assert "\n".join(["```text", *body, "```"]) in readme, command
        assert f"### `{command}`" in readme, command
