"""Issue 22, point 4: every write error is one line, on a full disk and on stdout.

The output directory is a tmpfs of a few kilobytes up to the whole result set (root
only: skipped otherwise): each run ends with exit 0 and the complete set, or exit 2, one
line naming the file and "No space left on device", and nothing but checkpoints left.
stdout closed, broken or full (subprocesses, as a shell would start them) is a non-zero
exit: one line, or nothing for a broken pipe.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from auger_uq.cli import main
from auger_uq.testing import tiny_study_text

ROOT = Path(__file__).resolve().parents[1]
SET = ["README.md", "index.html", "tiny", "tiny.nc"]


def cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


@contextlib.contextmanager
def tmpfs(path: Path, size: str):
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.strip()}")
    try:
        yield path
    finally:
        # lazy: a netCDF file handle a failed write left open in this process (xarray
        # caches them) would keep the mount busy
        subprocess.run(["umount", "-l", str(path)], check=True)


def _left(out: Path) -> list[str]:
    """What a failed run left in ``out``, checkpoints aside (and no temporary file)."""
    left = sorted(p.name for p in out.iterdir() if p.name != ".checkpoints")
    left += [str(p) for p in out.rglob("*.tmp")]
    return left


@pytest.mark.parametrize("size", ["4k", "24k", "120k", "400k", "700k", "64m"])
def test_a_run_on_a_small_disk_is_complete_or_one_line(tmp_path, size):
    study = tmp_path / "tiny.toml"
    study.write_text(tiny_study_text(name="tiny", seed=3))
    with tmpfs(tmp_path / "out", size) as out:
        rc, stdout, err = cli("run", study, "--out", out, "--no-progress")
        if size == "64m":
            assert rc == 0, err
            assert sorted(p.name for p in out.iterdir()) == SET
            return
        assert rc == 2, err
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert "tiny not written: cannot write" in err and "No space left on device" in err
        assert _left(out) == []


def test_a_batch_on_a_small_disk_is_one_line(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("gamma\n" + "4\n" * 3000)
    with tmpfs(tmp_path / "out", "4k") as out:
        rc, _, err = cli("solve", "--batch", src, "--out", out / "o.csv")
        assert rc == 2 and len(err.splitlines()) == 1, err
        assert f"--out: cannot write {out}/o.csv: No space left on device" in err
        assert list(out.iterdir()) == []


def _shell(command: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(["bash", "-c", command], env=env, capture_output=True, text=True,
                          timeout=120)


SOLVE = f"{sys.executable} -m auger_uq.cli solve --soil II --gamma 4"


@pytest.mark.parametrize("redirect, rc, needle", [
    (">&-", 2, "stdout is closed"),
    (">/dev/full", 2, "cannot write to stdout: No space left on device"),
])
def test_a_closed_or_full_stdout_is_one_line_and_not_0(redirect, rc, needle):
    r = _shell(f"{SOLVE} --json {redirect}")
    assert r.returncode == rc, r.stderr
    assert len(r.stderr.splitlines()) == 1 and needle in r.stderr, r.stderr


def test_a_broken_pipe_is_a_quiet_exit_141():
    r = _shell(f"{SOLVE} | true; exit ${{PIPESTATUS[0]}}")
    assert r.returncode == 141 and r.stderr == "", r.stderr
