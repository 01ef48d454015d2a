"""The tradeoffs kind through the one pipeline: NAME.nc with provenance, workers, resume.

A quick tradeoffs study (about 10 s of solves) is run three ways: in-process without
interruption; killed (SIGKILL) mid-run; resumed with ``--resume --workers 2``. The
resumed run reuses the checkpointed chunks, evaluates the rest on two worker
processes, and gives the uninterrupted run's numbers (every variable but the wall
times, :data:`auger_uq.studies.tradeoffs.TIMING_VARIABLES`).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq.cli import main
from auger_uq.model.params import SOIL_II, Drive
from auger_uq.model.solver import solve
from auger_uq.outputs.files import load_groups
from auger_uq.run.pipeline import checkpoint_dir, run_study
from auger_uq.scenario import ladder as ld
from auger_uq.spec.study_file import load_study
from auger_uq.studies.tradeoffs import PARTS, REFERENCE_OPTIONS, TIMING_VARIABLES

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
[study]
name = "trade"
kind = "tradeoffs"
title = "Tradeoffs, quick designs"
seed = 0
[tradeoffs]
accuracy = 1e-3
quick = true
"""

GROUPS = (*PARTS, "ladder_error_model_I", "ladder_error_model_II")
PROVENANCE = ("Conventions", "study_sha256", "study_text", "seed", "auger_uq_version",
              "numpy_version", "scipy_version", "xarray_version", "source", "history",
              "solver")


def numbers(name: str, ds: xr.Dataset) -> xr.Dataset:
    """The variables of a group fixed by the seed: no wall times, no attributes."""
    key = "ladder_error_model" if name.startswith("ladder_error_model") else name
    drop = list(TIMING_VARIABLES[key])
    if name == "work_precision":  # quick RK45 stops on a 0.3 s budget: n_rhs varies
        drop += ["n_rhs", "reason"]
    out = ds.drop_vars(drop)
    out.attrs = {}
    return out


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("study") / "trade.toml"
    path.write_text(STUDY)
    return path


@pytest.fixture(scope="module")
def uninterrupted(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("a")
    summary = run_study(load_study(study), out, progress=False)
    root, parts = load_groups(out / "trade.nc")
    return {"out": out, "summary": summary, "root": root, "parts": parts}


def test_name_nc_holds_every_dataset_with_the_provenance(uninterrupted):
    root, parts = uninterrupted["root"], uninterrupted["parts"]
    sha = hashlib.sha256(STUDY.encode()).hexdigest()
    assert tuple(parts) == GROUPS and root.attrs["groups"] == " ".join(GROUPS)
    for attrs in (root.attrs, *(ds.attrs for ds in parts.values())):
        assert all(k in attrs for k in PROVENANCE), sorted(set(PROVENANCE) - set(attrs))
        assert attrs["Conventions"] == "CF-1.10" and attrs["study_sha256"] == sha
        assert attrs["study_text"] == STUDY
    # the solver named is the one used: scipy and batch for the chart, batch for the UQ
    assert "scipy solve_ivp" in parts["work_precision"].attrs["solver"]
    assert "scipy" not in parts["uq_accuracy_cost"].attrs["solver"]
    assert "auger_uq.model.batch" in parts["uq_accuracy_cost"].attrs["solver"]
    assert "steady line" in parts["ladder"].attrs["solver"]
    assert json.loads(root.attrs["source"].split("settings: ", 1)[1])["quick"] is True
    # the study seed, and the calibration seed of the error models (reloadable)
    assert parts["ladder"].attrs["seed"] == 0
    em = ld.load_error_model(parts["ladder_error_model_II"])
    assert em.soil == "II" and em.n_points == 8 and em.bound.shape == (3, 12, 4)


def test_the_numbers_of_the_quick_study(uninterrupted):
    """Against the reference solver, and the values the former run_tradeoffs gave (seed 0)."""
    parts, s = uninterrupted["parts"], uninterrupted["summary"]
    wp = parts["work_precision"].sel(case="easy")
    ref = solve(SOIL_II, Drive.from_gamma(2.0), friction="mu_i", options=REFERENCE_OPTIONS)
    assert float(wp.zeta_reference) == ref.zeta
    batch = wp.method.values == "batch"
    assert np.all(wp.error.values[batch] < 1e-7)
    uq = parts["uq_accuracy_cost"].sel(case="breakdown")
    assert int(uq.reference_n_excluded.sum()) == 524  # of 3072 (no_steady_root 60, ...)
    assert s["uq_accuracy_cost"]["breakdown"]["trust"] == "saltelli"
    assert s["uq_accuracy_cost"]["smooth"]["pce"]["regression"][
        "evaluations_for_error_le_0.01"] == 128
    lad = s["ladder"]["by_soil"]
    assert lad["I"]["fraction_per_rung"]["steady"] == pytest.approx(38 / 256)
    assert lad["I"]["validation_max_actual_error"] == pytest.approx(3.3793331e-4, rel=1e-6)
    assert all(v["validation_points_over_accuracy"] == 0 for v in lad.values())


def test_the_report_reads_like_a_report(uninterrupted):
    text = (uninterrupted["out"] / "trade" / "report.md").read_text()
    assert "{" not in text and "}" not in text and "```" not in text  # no raw dicts, no JSON
    assert len(text.splitlines()) < 120
    for name in ("work_precision", "uq_accuracy_cost", "ladder"):
        line = next(x for x in text.splitlines() if x.startswith(f"- `{name}.png`: "))
        assert len(line) > len(name) + 40  # a caption, not only the name
    # rounded for reading: no number with more than 6 significant digits
    assert not re.search(r"\d\.\d{7,}", text)
    assert "| smooth (Soil-I, gamma 8) | 0.832-0.942 | 0 of 3072 |" in text


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_killed_then_resumed_on_two_workers_gives_the_same_numbers(study, uninterrupted,
                                                                   tmp_path):
    out = tmp_path / "out"
    ckdir = checkpoint_dir(load_study(study), out)
    total = uninterrupted["summary"]["chunks_evaluated"]
    assert total > 150 and uninterrupted["summary"]["chunks_from_checkpoint"] == 0
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "auger_uq.cli", "run", str(study), "--out",
                             str(out), "--no-progress"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not (ckdir.is_dir() and len(list(ckdir.glob("*.npz"))) >= 40):
        assert proc.poll() is None, f"ended before the kill: {proc.stderr.read()}"
        assert time.monotonic() < deadline, "no checkpoints in time"
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed = len(list(ckdir.glob("*.npz")))
    assert 40 <= killed < total and not (out / "trade.nc").exists()
    argv = ["run", str(study), "--out", str(out), "--no-progress", "--resume", "--workers", "2"]
    assert main(argv) == 0
    summary = json.loads((out / "trade" / "summary.json").read_text())
    assert summary["chunks_from_checkpoint"] == killed
    assert summary["chunks_evaluated"] == total - killed
    assert not ckdir.exists()
    _, parts = load_groups(out / "trade.nc")
    for name in GROUPS:
        xr.testing.assert_identical(numbers(name, parts[name]),
                                    numbers(name, uninterrupted["parts"][name]))


def test_ctrl_c_stops_a_scipy_measurement_at_once_where_interrupts_are_deferred():
    """A work-precision chunk runs inside BoundedCalls (Ctrl-C deferred to its end); the
    scipy solves, minutes of RK45 in the full study, take Ctrl-C at once."""
    from auger_uq._base.interrupt import deferred_interrupt, immediate_interrupt

    with deferred_interrupt(raise_at_exit=False) as record:
        deferred = signal.getsignal(signal.SIGINT)
        t0 = time.perf_counter()
        with pytest.raises(KeyboardInterrupt), immediate_interrupt():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5.0)  # stands for a long solve
        assert time.perf_counter() - t0 < 2.0
        assert signal.getsignal(signal.SIGINT) is deferred  # deferred again after the block
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert record.pending  # recorded, not raised
