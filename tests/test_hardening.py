"""Issue 13: no legal input may crash, hang, exhaust memory or overwrite what it should not.

One test (or a few) per item of the issue, in its order: data loss and unsafe writes,
memory, crashes and hangs, then a property-based test over study files and command
lines: every input ends with exit 0 and a complete result set, or exit 2, one line on
stderr and nothing new written.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import http.server
import io
import json
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from auger_uq._base import atomic
from auger_uq.cli import main
from auger_uq.outputs import plots
from auger_uq.outputs.report import write_results_readme
from auger_uq.run.budget import MEMORY_LIMIT_ENV, estimate_memory
from auger_uq.run.pipeline import RESULTS_README_MARK
from auger_uq.spec.study_file import load_study
from auger_uq.testing import tiny_study_text

ROOT = Path(__file__).resolve().parents[1]



def tiny(tmp_path: Path, name: str = "tiny", seed: int = 3, extra: str = "") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(tiny_study_text(name=name, seed=seed) + extra)
    return path


def cli(*argv: str) -> tuple[int, str, str]:
    """``auger-uq ARGV`` in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root``: kind, and size and content hash for regular files."""
    out: dict[str, tuple] = {}
    if not os.path.lexists(root):
        return out
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st_ = os.lstat(p)
            if stat.S_ISREG(st_.st_mode):
                out[str(p.relative_to(root))] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
            else:
                out[str(p.relative_to(root))] = (stat.S_IFMT(st_.st_mode),)
    return out


def assert_refused(rc: int, err: str, *needles: str) -> None:
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


def assert_complete(out: Path, name: str) -> None:
    """Exit 0 left the whole result set, no checkpoints and no staging directory."""
    for rel in (f"{name}.nc", f"{name}/report.md", f"{name}/summary.json", "README.md"):
        assert (out / rel).is_file(), rel
    assert list((out / name).glob("*.png"))
    assert not (out / ".checkpoints" / name).exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".staging")]
    assert RESULTS_README_MARK in (out / "README.md").read_text()


# --- 1. data loss and unsafe writes ---------------------------------------------------

def test_empty_out_is_refused_and_the_current_directory_untouched(tmp_path, monkeypatch):
    study = tiny(tmp_path)
    work = tmp_path / "project"
    work.mkdir()
    (work / "README.md").write_text("# the project's own README\n")
    monkeypatch.chdir(work)
    before = snapshot(work)
    for out in ("", "  "):
        rc, _, err = cli("run", study, "--out", out, "--no-progress")
        assert_refused(rc, err, "--out: must be a directory path")
    assert snapshot(work) == before


def test_a_readme_not_written_by_auger_uq_is_never_replaced(tmp_path):
    study = tiny(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "README.md").write_text("# notes I keep here\n")
    before = snapshot(out)
    rc, _, err = cli("run", study, "--out", out, "--no-progress")
    assert_refused(rc, err, "README.md was not written by auger-uq run")
    assert snapshot(out) == before


def test_the_generated_readme_carries_the_mark(tmp_path):
    """The mark the guard looks for is in what write_results_readme writes (report.py)."""
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "summary.json").write_text(json.dumps({"study": "s", "kind": "sweep_x"}))
    text = write_results_readme(tmp_path).read_text()
    assert RESULTS_README_MARK in text[:2000]


@pytest.fixture()
def batch_csv(tmp_path) -> Path:
    path = tmp_path / "in.csv"
    path.write_text("gamma,rpm\n2,120\n8,\n")
    return path


def test_batch_out_is_only_a_regular_file_or_a_new_path(tmp_path, batch_csv):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    link = tmp_path / "link.csv"
    link.symlink_to(precious)
    directory = tmp_path / "dir"
    directory.mkdir()
    cases = {fifo: "it is a FIFO", link: "it is a symbolic link", directory: "it is a directory",
             batch_csv: "is the input file"}
    device = tmp_path / "null"  # a copy of /dev/null's node: a regression replaces only it
    with contextlib.suppress(PermissionError):
        os.mknod(device, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        cases[device] = "it is a character device"
    for target, needle in cases.items():
        rc, _, err = cli("solve", "--batch", batch_csv, "--out", target)
        assert_refused(rc, err, "--out: ", needle)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and link.is_symlink()
    assert precious.read_text() == "keep me"
    assert batch_csv.read_text() == "gamma,rpm\n2,120\n8,\n"
    rc, _, err = cli("solve", "--batch", batch_csv, "--out", "")
    assert_refused(rc, err, "--out: must be a file path")
    # a regular file is replaced, a new path created
    for target in (precious, tmp_path / "new" / "out.csv"):
        rc, out, err = cli("solve", "--batch", batch_csv, "--out", target)
        assert rc == 0, err
        assert target.read_text().startswith("gamma,rpm,zeta,zeta_steady,status,reason\n")


@pytest.mark.parametrize(("text", "needles"), [
    ("gamma,gamma,rpm\n2,3,120\n", ["row 1 column 2", "duplicate column name 'gamma'"]),
    (" gamma ,rpm, gamma\n2,120,3\n", ["row 1 column 3", "duplicate column name 'gamma'"]),
    ("gamma,zeta\n2,0.5\n", ["row 1 column 2", "'zeta' is an output column"]),
    ("gamma,status\n2,ok\n", ["row 1 column 2", "'status' is an output column"]),
    ("zeta_steady,gamma\n2,0.5\n", ["row 1 column 1", "'zeta_steady' is an output column"]),
    ("gamma,,rpm\n2,,120\n", ["row 1 column 2", "no column name"]),
    ("gamma,rpm\n2,120\n8,120,7\n", ["row 3 column 3", "extra value '7'"]),
    ("rpm\n120\n", ["row 1", "needs a 'gamma' column"]),
    ("", ["empty file"]),
    ("gamma\n", ["no data rows"]),
])
def test_csv_that_would_lose_data_is_refused(tmp_path, text, needles):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    out = tmp_path / "out.csv"
    rc, _, err = cli("solve", "--batch", path, "--out", out)
    assert_refused(rc, err, f"--batch: {path}", *needles)
    assert not out.exists()


def test_csv_bom_spaces_and_blank_trailing_fields_are_accepted(tmp_path):
    clean = tmp_path / "clean.csv"
    clean.write_text("gamma,rpm,x_id\n2,120,a\n8,,b\n")
    excel = tmp_path / "excel.csv"
    excel.write_bytes("\ufeff gamma , rpm ,x_id \r\n2,120,a,\r\n\r\n8,,b\r\n".encode())
    outs = []
    for src in (clean, excel):
        out = tmp_path / f"{src.stem}.out.csv"
        rc, _, err = cli("solve", "--batch", src, "--out", out)
        assert rc == 0, err
        outs.append(out.read_text().replace("\r\n", "\n"))
    assert outs[0] == outs[1]
    header, first, second = outs[0].splitlines()[:3]
    assert header == "gamma,rpm,x_id,zeta,zeta_steady,status,reason"
    assert first.startswith("2,120,a,0.") and second.startswith("8,,b,0.")


# --- 2. memory ------------------------------------------------------------------------

@pytest.mark.parametrize(("extra", "key"), [
    ("", "[sobol] n_base"),
    ("PCE", "[pce] n_samples"),
    ("PROJ", "[pce] max_degree"),
])
def test_a_study_larger_than_the_memory_is_refused_before_work(tmp_path, monkeypatch, extra,
                                                               key):
    # projection at degree 12 over the 4 model inputs (13^4 nodes x 1820 terms, about
    # 1.7 GB) fits the 2 GiB plan: it is refused on a machine with 1 GB
    limit = "1G" if extra == "PROJ" else "16G"
    monkeypatch.setenv(MEMORY_LIMIT_ENV, limit)
    text = tiny_study_text(name="big", seed=0)
    if extra == "":
        text = text.replace("values = [2.0, 8.0]", "min = 1.5\nmax = 100.0\nn = 1000")
        text = text.replace("n_base = 16\nreplicates = 10",
                            "n_base = 65536\nreplicates = 10")
    elif extra == "PCE":
        text = text.replace("max_degree = 2", f"max_degree = 2\nn_samples = {2**30}")
    else:
        text = text.replace("max_degree = 2", "max_degree = 12\nmethod = \"projection\"")
    path = tmp_path / "big.toml"
    path.write_text(text)
    estimate = estimate_memory(load_study(path))
    # uq studies plan for at most 2 GiB whatever the machine (auger_uq.uq.study)
    assert estimate.total_bytes > (2**30 if extra == "PROJ" else 2 * 2**30)
    assert estimate.key == key
    out = tmp_path / "out"
    t0 = time.perf_counter()
    rc, _, err = cli("run", path, "--out", out, "--no-progress")
    assert time.perf_counter() - t0 < 10
    assert_refused(rc, err, f"{path}: {key}: the study needs about", "GB are available",
                   MEMORY_LIMIT_ENV)
    assert not out.exists()


def test_the_2_16_by_1000_gamma_study_is_estimated_above_its_output_arrays(tmp_path):
    text = tiny_study_text(name="big", seed=0).replace(
        "values = [2.0, 8.0]", "min = 1.5\nmax = 100.0\nn = 1000").replace(
        "n_base = 16\nreplicates = 10", "n_base = 65536\nreplicates = 10")
    (tmp_path / "big.toml").write_text(text)
    total = estimate_memory(load_study(tmp_path / "big.toml")).total_bytes
    # 10 replicates of 2^16 blocks of 2^5 rows at 1000 gammas: zeta, zeta_obs and status
    # alone are 3 arrays of 8 bytes per cell (503 GB); the engine holds about 2.7 times that
    cells = 10 * 2**16 * 2**5 * 1000
    assert 3 * 8 * cells < total < 10 * 3 * 8 * cells


def test_each_local_worker_process_adds_a_baseline(tmp_path):
    from auger_uq.run.budget import BASELINE_BYTES

    config = load_study(tiny(tmp_path))
    one = estimate_memory(config).total_bytes
    assert estimate_memory(config, workers=1).total_bytes == one
    assert estimate_memory(config, workers=4).total_bytes == one + 4 * BASELINE_BYTES


def test_memory_override_and_its_bad_values(tmp_path, monkeypatch):
    study = tiny(tmp_path)
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "1M")
    rc, _, err = cli("run", study, "--out", tmp_path / "out", "--no-progress")
    assert_refused(rc, err, "the study needs about")
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "lots")
    rc, _, err = cli("run", study, "--out", tmp_path / "out", "--no-progress")
    assert_refused(rc, err, f"{MEMORY_LIMIT_ENV}: must be a size")
    assert not (tmp_path / "out").exists()


PEAK_SCRIPT = """
import os, resource, sys, tempfile
from auger_uq.spec.study_file import load_study
from auger_uq.run.pipeline import run_study
with tempfile.TemporaryDirectory() as d:
    s = run_study(load_study(sys.argv[1]), d, progress=False)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, s["memory_estimate_gb"])
"""

PEAK_STUDIES = {
    # the PCE basis on the 12^4 tensor Gauss grid dominates: 20736 x 1365 terms (the PCE is
    # over the 4 model inputs; the index design's own plan is measured against traced
    # allocations in test_uq_study)
    "projection": ("max_degree = 2", "max_degree = 11\nmethod = \"projection\"", ""),
    # regression on 32768 points at degree 10 (sobol_soil_II's PCE): the fit is the peak
    "regression": ("max_degree = 2", "max_degree = 10\nn_samples = 32768", ""),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(PEAK_STUDIES))
def test_memory_estimate_against_the_measured_peak(tmp_path, case):
    old, new, _ = PEAK_STUDIES[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(tiny_study_text(name=case, seed=0).replace(old, new))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-c", PEAK_SCRIPT, str(path)], capture_output=True,
                       text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    peak, estimate_gb = map(float, r.stdout.split())
    peak_gb = peak / 1e9
    assert peak_gb > 0.7  # the case is large enough for its term to matter
    # never much below the real peak, and not so far above it that it refuses good studies
    assert 0.9 * peak_gb <= estimate_gb <= 1.6 * peak_gb, (peak_gb, estimate_gb)


# --- 3. crashes and hangs -------------------------------------------------------------

def _sigint_after(cmd: list[str], delay: float, cwd: Path,
                  when: Path | None = None) -> subprocess.CompletedProcess:
    """SIGINT ``delay`` s after the start, or after ``when`` exists (the work has begun:
    independent of the machine's load)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         cwd=cwd, env=env,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    if when is not None:
        deadline = time.monotonic() + 300
        while not when.exists() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    return subprocess.CompletedProcess(cmd, p.returncode, out, err)


def test_bounded_calls_give_the_same_arrays_as_one_call():
    from auger_uq._base.interrupt import BoundedCalls
    from auger_uq.scenario.zeta_model import ZetaModel

    model = ZetaModel(parameters=("mu_0", "eta"), gamma=(2.0, 8.0, 16.0), soil="I",
                      friction="constant")
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(0.4, 0.5, 23), rng.uniform(2e-4, 6e-4, 23)])
    bounded = BoundedCalls(model, max_solves=7)  # 2 rows (6 solves) per call: 12 calls
    assert bounded.rows_per_call() == 2
    for got, want in zip(bounded(x), model(x), strict=True):
        np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_ctrl_c_during_a_large_batch_solve_exits_130(tmp_path):
    rng = np.random.default_rng(0)
    gamma = np.exp(rng.uniform(np.log(2), np.log(32), 400_000))
    src = tmp_path / "big.csv"
    src.write_text("gamma\n" + "\n".join(repr(float(g)) for g in gamma) + "\n")
    out = tmp_path / "out.csv"
    r = _sigint_after([sys.executable, "-m", "auger_uq.cli", "solve", "--batch", str(src),
                       "--out", str(out)], 4.0, tmp_path)
    assert r.returncode == 130, (r.returncode, r.stderr[-2000:])
    assert r.stderr.strip() == f"auger-uq solve: interrupted: {out} not written"
    assert not out.exists()


@pytest.mark.slow
def test_ctrl_c_during_a_run_with_large_chunks_exits_130(tmp_path):
    study = tiny(tmp_path, "chunky", extra="[run]\nchunk_size = 16384\n").read_text()
    study = study.replace('friction = "constant"', 'friction = "mu_i"').replace(
        "values = [2.0, 8.0]", "values = [2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 32.0]").replace(
        "n_base = 16", "n_base = 4096")
    (tmp_path / "chunky.toml").write_text(study)
    out = tmp_path / "out"
    r = _sigint_after([sys.executable, "-m", "auger_uq.cli", "run", str(tmp_path / "chunky.toml"),
                       "--out", str(out), "--no-progress"], 0.5, tmp_path,
                      when=out / ".checkpoints" / "chunky")  # during the second chunk
    assert r.returncode == 130, (r.returncode, r.stderr[-2000:])
    assert len(r.stderr.splitlines()) == 1
    assert "interrupted: chunky not written" in r.stderr and "--resume" in r.stderr
    assert not (out / "chunky.nc").exists() and not (out / "chunky").exists()


@pytest.mark.parametrize(("extra", "replace", "needle"), [
    ("", ("seed = 3", f"seed = {2**64}"), "[study] seed: must be an integer in [0, 2^63 - 1]"),
    ("", ("values = [2.0, 8.0]", "values = [2.0, 1" + "0" * 400 + "]"), "[gamma] values"),
    ("", ("values = [2.0, 8.0]", "values = [2.0, 2.0, 8.0]"), "distinct numbers > 1"),
    ("", ("values = [2.0, 8.0]", "min = 2.0\nmax = 2.00001\nn = 1000"), "[gamma] n: "),
    ("", ('friction = "constant"', 'friction = "constant"\ngravity = 1e300'),
     "[model] gravity: must be in [0.1, 100] m/s^2"),
    ("", ('friction = "constant"', 'friction = "constant"\nrpm = 1e-300'),
     "[model] rpm: must be in [1, 1000] rev/min"),
    ("", ('friction = "constant"', 'friction = "constant"\nrpm = ' + "9" * 400),
     "[model] rpm: must be in [1, 1000] rev/min, got 999"),
    ("", ('friction = "constant"', 'friction = "constant"\ndepth = 1e-300'),
     "[model] depth: must be in [0.1, 10] m"),
    ("", ('name = "tiny"', 'name = "' + "t" * 300 + '"'),
     "[study] name: must be an identifier of at most 100 characters"),
    ("[run]\nscheduler = \"\"\n", None, "[run] scheduler: must be a dask.distributed"),
    ("[run]\nscheduler = \"garbage\"\n", None, "[run] scheduler: must be"),
])
def test_values_that_failed_after_the_work_are_refused_before_it(tmp_path, extra, replace,
                                                                  needle):
    path = tiny(tmp_path, extra=extra)
    if replace:
        path.write_text(path.read_text().replace(*replace))
    out = tmp_path / "out"
    t0 = time.perf_counter()
    rc, _, err = cli("run", path, "--out", out, "--no-progress")
    assert_refused(rc, err, str(path), needle)
    assert len(err) < 400 and time.perf_counter() - t0 < 5
    assert not out.exists()


def test_a_killed_runs_staging_directory_is_removed_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    stale = out / ".tiny.999999999.abc.staging"
    (stale / "tiny").mkdir(parents=True)
    (stale / "tiny.nc").write_text("half")
    alive = out / f".tiny.{os.getppid()}.abc.staging"  # a live process: left alone
    alive.mkdir()
    rc, _, err = cli("run", tiny(tmp_path), "--out", out, "--no-progress")
    assert rc == 0, err
    assert not stale.exists() and alive.is_dir()
    alive.rmdir()
    assert_complete(out, "tiny")


def test_largest_seed_is_stored_in_the_dataset(tmp_path):
    from auger_uq.uq import load_dataset

    out = tmp_path / "out"
    rc, _, err = cli("run", tiny(tmp_path, seed=2**63 - 1), "--out", out, "--no-progress")
    assert rc == 0, err
    assert_complete(out, "tiny")
    assert int(load_dataset(out / "tiny.nc").attrs["seed"]) == 2**63 - 1


@pytest.mark.parametrize("case", ["nc_dir", "readme_dir", "checkpoints_file", "name_file",
                                  "summary_dir", "corrupt_summary", "out_file"])
def test_outputs_in_the_way_are_refused_before_work(tmp_path, case):
    out = tmp_path / "out"
    out.mkdir()
    if case == "nc_dir":
        (out / "tiny.nc").mkdir()
    elif case == "readme_dir":
        (out / "README.md").mkdir()
    elif case == "checkpoints_file":
        (out / ".checkpoints").write_text("")
    elif case == "name_file":
        (out / "tiny").write_text("")
    elif case == "summary_dir":
        (out / "tiny").mkdir()
        (out / "tiny" / "summary.json").mkdir()
    elif case == "corrupt_summary":
        (out / "other").mkdir()
        (out / "other" / "summary.json").write_text('{"study": "other", "ki')
    else:
        out.rmdir()
        out.write_text("")
    study = tiny(tmp_path)
    before = snapshot(tmp_path)
    rc, _, err = cli("run", study, "--out", out, "--no-progress")
    assert_refused(rc, err, "--out: ")
    if case == "corrupt_summary":
        assert "other/summary.json is not a readable summary" in err
    assert snapshot(tmp_path) == before


def _interrupting(monkeypatch, target: str, after: bool = False):
    """Make ``auger_uq.<target>`` raise KeyboardInterrupt (or send SIGINT after it ran)."""
    import importlib

    module_name, func_name = target.rsplit(".", 1)
    module = importlib.import_module(f"auger_uq.{module_name}")
    original = getattr(module, func_name)

    def patched(*args, **kwargs):
        if not after:
            raise KeyboardInterrupt
        result = original(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        return result

    monkeypatch.setattr(module, func_name, patched)


def test_ctrl_c_after_the_dataset_was_staged_writes_nothing_and_keeps_checkpoints(
        tmp_path, monkeypatch):
    out = tmp_path / "out"
    study = tiny(tmp_path)
    _interrupting(monkeypatch, "outputs.uq_figures.plot_uq")  # after NAME.nc was written (staged)
    rc, _, err = cli("run", study, "--out", out, "--no-progress")
    assert rc == 130 and len(err.splitlines()) == 1, err
    assert "interrupted: tiny not written" in err and "--resume" in err
    assert sorted(p.name for p in out.iterdir()) == [".checkpoints"]
    monkeypatch.undo()
    # --resume with another chunk size would reuse nothing: refused, the checkpoints kept
    files = sorted((out / ".checkpoints" / "tiny").glob("*.npz"))
    assert files
    rc, _, err = cli("run", study, "--out", out, "--no-progress", "--resume", "--chunk-size", "7")
    assert_refused(rc, err, "--chunk-size: the", "were cut with chunk_size 64, got 7",
                   "--chunk-size 64 with --resume")
    assert sorted((out / ".checkpoints" / "tiny").glob("*.npz")) == files
    rc, stdout, err = cli("run", study, "--out", out, "--no-progress", "--resume")
    assert rc == 0, err
    assert f"0 chunks evaluated, {len(files)} from checkpoints" in stdout
    assert_complete(out, "tiny")


def test_ctrl_c_while_publishing_completes_the_outputs_and_says_so(tmp_path, monkeypatch):
    out = tmp_path / "out"
    _interrupting(monkeypatch, "run.publish.publish_set", after=True)
    rc, _, err = cli("run", tiny(tmp_path), tiny(tmp_path, "second"), "--out", out,
                     "--no-progress")
    assert rc == 130, err
    assert err.strip() == (f"auger-uq run: interrupted: tiny written ({out}/tiny.nc, "
                           f"{out}/tiny/); not run: second")
    assert_complete(out, "tiny")
    assert not (out / "second.nc").exists()


def test_no_space_left_while_writing_a_figure(tmp_path, monkeypatch):
    out = tmp_path / "out"
    study = tiny(tmp_path)
    original = atomic.atomic_write

    def full_disk(path, write):
        if str(path).endswith(".png"):
            return original(path, lambda tmp: (_ for _ in ()).throw(
                OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))))
        return original(path, write)

    monkeypatch.setattr(atomic, "atomic_write", full_disk)
    monkeypatch.setattr(plots, "atomic_write", full_disk)  # the figures' own name for it
    rc, _, err = cli("run", study, "--out", out, "--no-progress")
    assert_refused(rc, err, "tiny not written: cannot write", f"{out}/tiny/",
                   "No space left on device", "run again with --resume")
    assert sorted(p.name for p in out.iterdir()) == [".checkpoints"]
    assert not list(out.rglob("*.tmp"))
    monkeypatch.undo()
    rc, stdout, err = cli("run", study, "--out", out, "--no-progress", "--resume")
    assert rc == 0 and "0 chunks evaluated" in stdout, err
    assert_complete(out, "tiny")


# --- scheduler handshakes, against servers started here on 127.0.0.1 ------------------------

@contextlib.contextmanager
def _server(kind: str):
    if kind == "http":
        srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                              http.server.BaseHTTPRequestHandler)
        thread = threading.Thread(target=srv.serve_forever, daemon=True)
        thread.start()
        try:
            yield srv.server_address[1]
        finally:
            srv.shutdown()
            srv.server_close()
        return
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    stop = threading.Event()

    def serve() -> None:
        sock.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with conn:  # 8 bytes of 0xff: a "message" of 2^64 - 1 bytes (3 EiB... to 16 EiB)
                conn.sendall(b"\xff" * 64)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield sock.getsockname()[1]
    finally:
        stop.set()
        thread.join()
        sock.close()


@pytest.mark.parametrize(("kind", "needle"), [
    ("http", "no handshake within 1 s"),
    ("garbage", "a first message of 18446744073709551615 bytes"),
])
def test_a_port_that_is_no_scheduler_fails_in_seconds(tmp_path, monkeypatch, kind, needle):
    monkeypatch.setenv("AUGER_UQ_SCHEDULER_TIMEOUT", "1")
    out = tmp_path / "out"
    with _server(kind) as port:
        t0 = time.perf_counter()
        rc, _, err = cli("run", tiny(tmp_path), "--out", out, "--no-progress",
                         "--scheduler", f"tcp://127.0.0.1:{port}")
        elapsed = time.perf_counter() - t0
    assert_refused(rc, err, "--scheduler: ", "is not a dask.distributed scheduler", needle)
    assert elapsed < 5
    assert not out.exists()


@pytest.mark.parametrize(("address", "needle"), [
    ("garbage", "missing port number"), ("", "must be a dask.distributed scheduler address"),
    (" ", "must be a dask.distributed scheduler address"),
    ("http://127.0.0.1:80", "unknown address scheme 'http'"),
    ("tcp://127.0.0.1:99999", "not a scheduler address"),
])
def test_malformed_scheduler_addresses_fail_at_once(tmp_path, address, needle):
    t0 = time.perf_counter()
    rc, _, err = cli("run", tiny(tmp_path), "--out", tmp_path / "out", "--scheduler", address)
    assert_refused(rc, err, f"--scheduler: {needle}")
    assert time.perf_counter() - t0 < 2


# --- 4. every input: a complete result set, or one line and nothing new -------------------

HOSTILE_VALUES: dict[tuple[str, str], list] = {
    ("study", "seed"): [0, 7, 2**63 - 1, 2**63, 2**64, -1, 1.5, "1", True],
    ("model", "soil"): ["I", "II", "III", "", 1],
    ("model", "friction"): ["constant", "mu_i", "none"],
    ("model", "gravity"): [9.81, 1.62, 0.1, 100.0, 1e300, 1e-300, 0.0, -9.81, 10**400],
    ("model", "rpm"): [120.0, 1.0, 1000.0, 1e-300, 1e300, 0.0, float("nan")],
    ("model", "depth"): [1.0, 0.2, 10.0, 0.0, 11.0, float("inf")],
    ("gamma", "values"): [[2.0, 8.0], [8.0, 2.0], [4.0], [2.0, 2.0], [1.0, 2.0], [],
                          [2.0, 10**400], [2.0, "8"]],
    ("noise", "sigma"): [0.1, 0.0, 1.0, -0.1, 2.0],
    ("sobol", "n_base"): [8, 16, 3, 0, 2**17, 2**400],
    ("sobol", "replicates"): [10, 20, 9, 10**400],
    ("pce", "max_degree"): [1, 2, 0, 13],
    ("pce", "n_samples"): [0, 32, 3, 2**30, -1],
    ("run", "chunk_size"): [64, 1, 7, 0, 100001],
    ("run", "scheduler"): ["", "garbage", "tcp://127.0.0.1:9", "foo://x:1"],
}
OUT_TARGETS = ["new", "empty", "file", "foreign_readme", "nc_dir", "checkpoints_file"]


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if value != value else ("inf" if value == float("inf") else repr(value))
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


@st.composite
def studies(draw) -> dict[str, dict]:
    data = {"study": {"name": "fz", "kind": "uq", "seed": 1},
            "model": {"soil": "I", "friction": "constant"}, "gamma": {"values": [2.0, 8.0]},
            "sobol": {"n_base": 8, "replicates": 10},
            "pce": {"max_degree": 1}}
    for (table, key), values in HOSTILE_VALUES.items():
        if draw(st.integers(0, 19)) < 1:  # each key changed in one example out of twenty
            data.setdefault(table, {})[key] = draw(st.sampled_from(values))
    return data


def _prepare_out(root: Path, target: str) -> str:
    out = root / "out"
    if target == "empty":
        return ""
    if target == "file":
        out.write_text("a file")
    elif target == "foreign_readme":
        out.mkdir()
        (out / "README.md").write_text("# not auger_uq's\n")
    elif target == "nc_dir":
        (out / "fz.nc").mkdir(parents=True)
    elif target == "checkpoints_file":
        out.mkdir()
        (out / ".checkpoints").write_text("")
    return str(out)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(study=studies(), target=st.sampled_from(["new"] * 6 + OUT_TARGETS),
       chunk=st.sampled_from([None] * 6 + ["32", "1", "0", "x", "100001"]),
       workers=st.sampled_from([None] * 6 + ["0", "1", "-1", "257"]))
def test_every_input_gives_a_complete_result_or_one_line_and_nothing_new(
        tmp_path_factory, monkeypatch, study, target, chunk, workers):
    monkeypatch.setenv("AUGER_UQ_SCHEDULER_TIMEOUT", "1")
    root = tmp_path_factory.mktemp("fuzz")
    text = "\n".join(f"[{table}]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in body.items())
                     for table, body in study.items())
    (root / "fz.toml").write_text(text)
    out = _prepare_out(root, target)
    argv = ["run", str(root / "fz.toml"), "--out", out, "--no-progress"]
    argv += ["--chunk-size", chunk] if chunk else []
    argv += ["--workers", workers] if workers else []
    before = snapshot(root)
    rc, _, err = cli(*argv)
    event(f"exit {rc}")
    assert rc in (0, 2), (rc, err)
    if rc == 2:
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert snapshot(root) == before
    else:
        assert_complete(Path(out), "fz")
