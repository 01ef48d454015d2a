"""Issue 22, point 1: a result set is published as one set, at every instant of a kill -9.

A publishing process is killed (SIGKILL, by itself) just before its k-th file-system call
(rename, replace, unlink, rmdir, open, exchange), for every k from the first call to the
last, with the kernel's exchange and with the two-rename fallback. At every instant the
set a reader resolves is exactly the old one or exactly the new one (every file of
``NAME/`` and ``NAME.nc``), and after the next run's recovery the directory holds exactly
one of them, nothing of the other and no staging left.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from auger_uq.run import publish
from auger_uq.run.publish import publish_set, read_result_set, recover_publications

ROOT = Path(__file__).resolve().parents[1]

KILLER = r"""
import os, signal, sys
from pathlib import Path
import auger_uq.run.publish as pub
k, fallback = int(sys.argv[1]), sys.argv[2] == "1"
calls = [0]
def counted(func):
    def call(*args, **kwargs):
        calls[0] += 1
        if calls[0] == k:
            os.kill(os.getpid(), signal.SIGKILL)
        return func(*args, **kwargs)
    return call
for name in ("rename", "replace", "unlink", "rmdir", "open"):
    setattr(os, name, counted(getattr(os, name)))
pub.exchange = counted((lambda a, b: False) if fallback else pub.exchange)
pub.publish_set(Path(sys.argv[3]), Path(sys.argv[4]), "p")
print(calls[0])
"""


def _set(directory: Path, label: str, figures: tuple[str, ...]) -> dict[str, bytes]:
    """Write a result set of study ``p`` into ``directory``; its files' bytes by path."""
    dataset = f"dataset {label} ".encode() * 1000
    files = {"p.nc": dataset, "p/report.md": f"report of {label}".encode()}
    files.update({f"p/{fig}": f"{fig} of {label}".encode() for fig in figures})
    summary = {"study": "p", "label": label,
               "dataset_sha256": hashlib.sha256(dataset).hexdigest()}
    files["p/summary.json"] = json.dumps(summary).encode()
    for rel, data in files.items():
        (directory / rel).parent.mkdir(parents=True, exist_ok=True)
        (directory / rel).write_bytes(data)
    return files


def _files(out: Path) -> dict[str, bytes]:
    """The set in ``out``: ``p.nc`` and every file below ``p/``."""
    got = {}
    if (out / "p.nc").is_file():
        got["p.nc"] = (out / "p.nc").read_bytes()
    for path in sorted((out / "p").rglob("*")) if (out / "p").is_dir() else ():
        got[str(path.relative_to(out))] = path.read_bytes()
    return got


def _prepare(tmp: Path) -> tuple[Path, Path, dict, dict]:
    out = tmp / "out"
    out.mkdir()
    old = _set(out, "old", ("unify.png", "zeta_gamma.png"))  # a sweep's figures
    staging = out / ".p.999999999.abc.staging"  # the pid of no process
    new = _set(staging, "new", ("sobol.png",))
    return out, staging, old, new


def _kill_at(k: int, fallback: bool, staging: Path, out: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", KILLER, str(k), "1" if fallback else "0",
                           str(staging), str(out)], env=env, capture_output=True, text=True,
                          timeout=60)


@pytest.mark.parametrize("fallback", [False, True], ids=["exchange", "two_renames"])
def test_a_kill_at_every_instant_of_publication_leaves_the_old_or_the_new_set(
        tmp_path, fallback):
    outcomes = []
    k = 0
    while True:
        k += 1
        case = tmp_path / f"k{k}"
        case.mkdir()
        out, staging, old, new = _prepare(case)
        r = _kill_at(k, fallback, staging, out)
        finished = r.returncode == 0
        assert finished or r.returncode == -9, r.stderr
        # what a reader resolves now: exactly one set, its summary and its dataset
        summary, directory, dataset = read_result_set(out, "p")
        with dataset:
            data, path = dataset.read(), Path(dataset.name)
        label = summary["label"]
        want = old if label == "old" else new
        assert data == want["p.nc"]
        assert _files(directory.parent) | {"p.nc": want["p.nc"]} == want, f"mixed at k={k}"
        # the public pair is never mixed: it disagrees only while the new set waits
        public = _files(out)
        if public != want:
            assert label == "new" and path.parent.name.endswith(".publishing")
            assert public.get("p.nc") == old["p.nc"]
            shown = {k_: v for k_, v in public.items() if k_ != "p.nc"}
            assert shown == {k_: v for k_, v in new.items() if k_ != "p.nc"} or (
                fallback and not (out / "p").exists())  # two renames: absent between them
        # the next run's recovery leaves exactly one set and nothing else
        recover_publications(out, "p")
        after = _files(out)
        assert after in (old, new), f"not one whole set after recovery at k={k}"
        assert after == want or label == "old"  # a published directory is never undone
        assert sorted(p.name for p in out.iterdir()) == ["p", "p.nc"]
        outcomes.append("new" if after == new else "old")
        if finished:
            assert int(r.stdout) == k - 1  # killed before every call it made, in turn
            break
    assert len(outcomes) >= 8, outcomes  # many instants, not one
    assert outcomes[0] == "old" and outcomes[-1] == "new"
    assert outcomes == sorted(outcomes, key=["old", "new"].index)  # old, then only new


def test_a_reader_during_repeated_publications_always_sees_one_whole_set(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    sets = {"s0": _set(out, "s0", ("a.png",))}
    stop = threading.Event()
    seen: list[str] = []
    errors: list[str] = []

    def reader() -> None:
        while not stop.is_set():
            summary, _, dataset = read_result_set(out, "p", tries=1000)
            with dataset:
                if dataset.read() != sets[summary["label"]]["p.nc"]:
                    errors.append(summary["label"])
            seen.append(summary["label"])

    thread = threading.Thread(target=reader)
    thread.start()
    try:
        for i in range(1, 60):
            staging = out / f".p.{os.getpid()}.r{i}.staging"
            sets[f"s{i}"] = _set(staging, f"s{i}", (f"f{i % 3}.png",))
            publish_set(staging, out, "p")
    finally:
        stop.set()
        thread.join()
    assert not errors
    assert len(set(seen)) > 1
    assert _files(out) == sets["s59"]


def test_the_exchange_swaps_two_directories(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("in a")
    (b / "y").write_text("in b")
    if not publish.exchange(a, b):
        pytest.skip("no renameat2(RENAME_EXCHANGE) on this file system")
    assert [p.name for p in a.iterdir()] == ["y"] and [p.name for p in b.iterdir()] == ["x"]
