"""Scale out and survive: backends give the same dataset, checkpoints, resume after SIGKILL."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq.run.checkpoint import ChunkCheckpoint, chunk_key
from auger_uq.run.pipeline import checkpoint_dir, dask_map, run_study
from auger_uq.spec.study_file import load_study
from auger_uq.testing import tiny_study_text
from auger_uq.uq import load_dataset

ROOT = Path(__file__).resolve().parents[1]

TINY = tiny_study_text(gammas=(2.0, 4.0, 8.0))

# ~200 chunks of 8 rows, about 10 s in-process: long enough to be killed mid-run.
LONG = """
[study]
name = "long"
kind = "uq"
seed = 11
[model]
soil = "I"
friction = "mu_i"
[gamma]
values = [2.0, 4.0, 8.0, 16.0]
[sobol]
n_base = 8
replicates = 10
[pce]
max_degree = 2
[run]
chunk_size = 8
"""


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 dashboard_address=":0")
    try:
        yield c
    finally:
        c.close(timeout=60)  # an error, not a hang, if the cluster does not go down


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny study and its in-process dataset (chunk_size 64)."""
    d = tmp_path_factory.mktemp("tiny")
    (d / "tiny.toml").write_text(TINY)
    cfg = load_study(d / "tiny.toml")
    summary = run_study(cfg, d / "ref", progress=False)
    return cfg, load_dataset(d / "ref" / "tiny.nc"), summary


def test_local_dask_cluster_gives_the_in_process_dataset(tiny, cluster, tmp_path) -> None:
    cfg, ref, ref_summary = tiny
    summary = run_study(cfg, tmp_path, progress=False, scheduler=cluster.scheduler_address)
    xr.testing.assert_identical(load_dataset(tmp_path / "tiny.nc"), ref)
    # The cluster really did the work, in as many chunks as the in-process run.
    assert summary["chunks_evaluated"] == ref_summary["chunks_evaluated"] > 1
    assert not checkpoint_dir(cfg, tmp_path).exists()  # removed after success


@pytest.mark.parametrize(("workers", "chunk_size"), [(0, 5), (0, 1000), (2, 7)])
def test_dataset_does_not_depend_on_workers_or_chunking(tiny, tmp_path, workers,
                                                        chunk_size) -> None:
    cfg, ref, ref_summary = tiny
    cfg = dataclasses.replace(cfg, chunk_size=chunk_size)
    summary = run_study(cfg, tmp_path, progress=False, workers=workers)
    xr.testing.assert_identical(load_dataset(tmp_path / "tiny.nc"), ref)
    # one model call per chunk of solved rows: each replicate of the direct design (2^k of its
    # 2^(k+1) rows per base sample differ in more than the noise), then the PCE design
    settings = json.loads(ref.attrs["index_settings"])
    reps = int(ref.sobol_replicates.max())
    rows = settings["n_base"] * 2 ** ref.sizes["parameter_model"]
    n_pce = int(ref.n_evaluations.sel(uq_method="pce"))

    def chunks(size: int) -> int:
        return reps * -(-rows // size) + -(-n_pce // size)

    assert ref_summary["chunks_evaluated"] == chunks(64)
    assert summary["chunks_evaluated"] == chunks(chunk_size)


def test_cli_scheduler_key_of_the_study_file(tiny, cluster, tmp_path) -> None:
    cfg, ref, _ = tiny
    study = tmp_path / "tiny.toml"
    study.write_text(TINY + f'[run]\nscheduler = "{cluster.scheduler_address}"\n')
    r = subprocess.run([sys.executable, "-m", "auger_uq.cli", "run", str(study), "--out",
                        str(tmp_path / "out"), "--no-progress"], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 0, r.stderr
    got = load_dataset(tmp_path / "out" / "tiny.nc")
    assert got.attrs.pop("study_text") == study.read_text()  # the study file differs ...
    got.attrs["study_sha256"] = ref.attrs["study_sha256"]
    got.attrs["study_text"] = ref.attrs["study_text"]
    xr.testing.assert_identical(got, ref)  # ... and nothing else
    assert re.search(r"\d+ chunks evaluated, 0 from checkpoints", r.stdout)


def _square(x):
    return x.sum(axis=1) ** 2, np.zeros(x.shape[0], dtype=np.int64)


def test_dask_map_streams_in_order_and_cancels_on_close(cluster) -> None:
    from distributed import Client

    chunks = [np.full((3, 2), float(i)) for i in range(12)]
    pulled = []

    def source():
        for c in chunks:
            pulled.append(1)
            yield c

    with Client(cluster.scheduler_address, set_as_default=False) as client:
        mapped = dask_map(client, window=3)(_square, source())
        first = next(mapped)
        # lazy: the window, and one more per result fetched so far (at most the window)
        assert 3 < len(pulled) <= 6
        np.testing.assert_array_equal(first[0], np.zeros(3))
        rest = list(mapped)
        assert [float(z[0]) for z, _ in [first, *rest]] == [(2.0 * i) ** 2 for i in range(12)]
        mapped = dask_map(client, window=4)(_square, chunks)
        next(mapped)
        mapped.close()  # cancels the three still in flight
        deadline = time.monotonic() + 10
        while client.futures and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not client.futures


@dataclass(frozen=True)
class Affine:
    """A picklable model with a complete repr, like ZetaModel."""

    scale: float

    def __call__(self, x):
        return self.scale * x[:, :1] + x[:, 1:2], (x[:, :1] > 0.5).astype(np.int64)


def _counting_map(calls):
    def inner(func, chunks):
        chunks = list(chunks)
        calls.append(len(chunks))
        return map(func, chunks)

    return inner


def test_checkpoint_resumes_by_content_whatever_the_order(tmp_path) -> None:
    rng = np.random.default_rng(0)
    chunks = [rng.random((5, 2)) for _ in range(6)]
    model = Affine(2.0)
    calls: list[int] = []
    ck = ChunkCheckpoint(tmp_path / "ck", _counting_map(calls))
    first = list(ck(model, chunks))
    assert calls == [6] and ck.evaluated == 6 and ck.reused == 0
    assert len(ck.files()) == 6
    # resume, chunks in another order, one checkpoint lost, one truncated, one corrupted:
    # only those three are evaluated; everything comes back bit-identical and in order.
    order = [3, 0, 5, 1, 4, 2]
    ck.path(chunk_key(model, chunks[4])).unlink()
    broken = ck.path(chunk_key(model, chunks[1]))
    broken.write_bytes(broken.read_bytes()[:40])
    flipped = ck.path(chunk_key(model, chunks[2]))  # one bit of the data lost (a power cut)
    raw = bytearray(flipped.read_bytes())
    raw[raw.index(first[2][0].tobytes()[:8]) + 3] ^= 0x10
    flipped.write_bytes(bytes(raw))
    calls.clear()
    ck2 = ChunkCheckpoint(tmp_path / "ck", _counting_map(calls), resume=True)
    again = list(ck2(model, [chunks[i] for i in order]))
    assert calls == [3] and ck2.evaluated == 3 and ck2.reused == 3
    for got, i in zip(again, order, strict=True):
        for a, b in zip(got, first[i], strict=True):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
    # another model (repr) or no resume: nothing reused
    calls.clear()
    ck3 = ChunkCheckpoint(tmp_path / "ck", _counting_map(calls), resume=True)
    list(ck3(Affine(3.0), chunks))
    assert ck3.reused == 0 and calls == [6]
    calls.clear()
    ck4 = ChunkCheckpoint(tmp_path / "ck", _counting_map(calls), resume=False)
    list(ck4(model, chunks))
    assert ck4.reused == 0 and calls == [6]
    (tmp_path / "ck" / ".abc.tmp").write_bytes(b"half a chunk")  # a kill mid-write
    ck4.remove()
    assert not (tmp_path / "ck").exists()


def _wait_for(predicate, proc, timeout=120.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"run ended (status {proc.returncode}) before the kill: "
                                 f"{proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError("no checkpoint appeared in time")
        time.sleep(0.01)


def _children(pid: int) -> list[int]:
    """Child processes of ``pid`` (Linux /proc)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_sigkill_then_resume_gives_the_uninterrupted_dataset(tmp_path) -> None:
    study = tmp_path / "long.toml"
    study.write_text(LONG)
    out = tmp_path / "out"
    cfg = load_study(study)
    full = run_study(cfg, out, progress=False)  # the uninterrupted run, into the same OUT
    good = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    ref = load_dataset(out / "long.nc")
    total = full["chunks_evaluated"]
    assert total >= 50 and full["chunks_from_checkpoint"] == 0
    ckdir = checkpoint_dir(cfg, out)
    assert not ckdir.exists()

    def start(*extra: str) -> subprocess.Popen:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
        return subprocess.Popen([sys.executable, "-m", "auger_uq.cli", "run", str(study),
                                 "--out", str(out), "--no-progress", *extra], cwd=ROOT,
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)

    def n_files() -> int:
        return len(list(ckdir.glob("*.npz"))) if ckdir.is_dir() else 0

    # 1: a fresh run killed after its first checkpoints
    proc = start()
    _wait_for(lambda: n_files() >= 3, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first_kill = n_files()
    assert 3 <= first_kill < total
    # the good results of the earlier run are untouched, nothing truncated was left
    for p, data in good.items():
        assert p.read_bytes() == data, p
    # 2: resumed on two worker processes, killed again once it has added checkpoints
    proc = start("--resume", "--workers", "2")
    _wait_for(lambda: n_files() >= first_kill + 3, proc)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    second_kill = n_files()
    assert second_kill < total
    assert len(workers) >= 2
    deadline = time.monotonic() + 20
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in workers if _alive(p)]  # the pool's workers went with their parent
    for p, data in good.items():
        assert p.read_bytes() == data, p
    # 3: resumed to the end: only what was not checkpointed is evaluated
    proc = start("--resume")
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    m = re.search(r"(\d+) chunks evaluated, (\d+) from checkpoints", stdout)
    assert m, stdout
    evaluated, reused = int(m[1]), int(m[2])
    assert reused == second_kill and evaluated == total - second_kill < total
    summary = json.loads((out / "long" / "summary.json").read_text())
    assert (summary["chunks_evaluated"], summary["chunks_from_checkpoint"]) == (evaluated, reused)
    xr.testing.assert_identical(load_dataset(out / "long.nc"), ref)
    assert not ckdir.exists() and not (out / ".checkpoints").exists()
    assert not list(out.rglob("*.tmp")) and not list(out.rglob(".*.tmp"))


def test_ctrl_c_is_one_line_and_keeps_the_checkpoints(tmp_path) -> None:
    study = tmp_path / "long.toml"
    study.write_text(LONG)
    out = tmp_path / "out"
    ckdir = checkpoint_dir(load_study(study), out)
    proc = subprocess.Popen([sys.executable, "-m", "auger_uq.cli", "run", str(study), "--out",
                             str(out), "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for(lambda: ckdir.is_dir() and len(list(ckdir.glob("*.npz"))) >= 3, proc)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert len(stderr.splitlines()) == 1 and "--resume" in stderr and str(ckdir) in stderr
    assert len(list(ckdir.glob("*.npz"))) >= 3 and not (out / "long.nc").exists()
