"""Publication of a result set: ``DIR/NAME/`` and ``DIR/NAME.nc`` replaced as one set.

A study is written into a staging directory ``DIR/.NAME.PID.R.staging`` (``NAME/`` and
``NAME.nc`` in it). Publishing it keeps this invariant at every instant, a ``kill -9``
included:

1. ``DIR/NAME/`` is one whole result directory, old or new, never a mix: it is
   swapped with the staged one by one ``renameat2(RENAME_EXCHANGE)`` (Linux >= 3.15;
   elsewhere two renames, between which ``DIR/NAME/`` is briefly absent, never mixed).
   Nothing of the old directory survives: it ends in the staging directory, removed.
2. ``DIR/NAME.nc`` is one whole dataset, old or new (one rename).
3. ``NAME/summary.json`` records ``dataset_sha256``, the SHA-256 of its ``NAME.nc``. The
   directory is swapped first, the dataset renamed second, so the only state in which
   the pair disagrees is "new directory, old dataset", while the new dataset waits in
   ``DIR/.NAME.PID.R.publishing/NAME.nc``. A reader resolves it with
   :func:`read_result_set` (the summary is the truth: its dataset is the one whose
   hash it records), and the next run of the study in ``DIR`` (or
   :func:`recover_publications`) completes it.

The staging directory is renamed to ``.publishing`` (one rename) when the set is
complete and its ``publication.json`` names the hash of the new ``summary.json``: before
that rename, a killed run's staging is discarded (the old set stays); after it, it is
rolled forward. Once both are in place it is renamed ``.removing`` and removed (it holds
the old ``NAME/``); the next run removes one that a kill left. Publications and
recoveries of ``DIR`` hold an exclusive ``flock`` on ``DIR``, so two runs into one
``DIR`` never interleave their steps.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import hashlib
import json
import os
import shutil
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from auger_uq._base.atomic import OutputError

__all__ = ["STAGING_SUFFIX", "PUBLISHING_SUFFIX", "publish_set", "read_result_set",
           "recover_publications", "sha256_file"]

STAGING_SUFFIX = ".staging"
PUBLISHING_SUFFIX = ".publishing"
REMOVING_SUFFIX = ".removing"
"""A publishing directory whose set is in place, being removed (its rest is garbage)."""
RECORD = "publication.json"
"""File of a staging directory naming the hash of the summary.json being published."""

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def sha256_file(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes (hex), read in 1 MiB blocks."""
    with open(path, "rb") as fh:
        return _sha256_of(fh)


def _sha256_of(fh: BinaryIO) -> str:
    digest = hashlib.sha256()
    while block := fh.read(1 << 20):
        digest.update(block)
    return digest.hexdigest()


def _renameat2():
    try:
        func = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return None
    func.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                     ctypes.c_uint]
    func.restype = ctypes.c_int
    return func


_RENAMEAT2 = _renameat2()


def exchange(a: Path, b: Path) -> bool:
    """Swap the directory entries ``a`` and ``b`` atomically; False if not supported here."""
    if _RENAMEAT2 is None:
        return False
    if _RENAMEAT2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False  # the file system (or kernel) has no exchange: two renames
    raise OSError(code, os.strerror(code), str(a))


@contextlib.contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    """An exclusive ``flock`` on the directory ``out_dir`` for the block."""
    fd = os.open(out_dir, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _summary_hash(directory: Path) -> str | None:
    try:
        return sha256_file(directory / "summary.json")
    except OSError:
        return None


def _remove(path: Path) -> None:
    """Remove a file, a symbolic link or a directory tree (absent: nothing)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISDIR(mode):
        shutil.rmtree(path)
    else:
        os.unlink(path)


def _roll_forward(publishing: Path, out_dir: Path, name: str) -> None:
    """Steps 2-4 of a publication whose staging is ``publishing`` (idempotent).

    The new ``NAME/`` is in place when ``DIR/NAME/summary.json`` hashes as recorded;
    otherwise ``publishing/NAME`` is the new one and is swapped in.
    """
    record = json.loads((publishing / RECORD).read_text())
    target, staged = out_dir / name, publishing / name
    if _summary_hash(target) != record["summary_sha256"] and os.path.lexists(staged):
        if os.path.lexists(target):
            if not exchange(staged, target):  # two renames: the old one aside, the new in
                os.rename(target, publishing / f"old.{name}")
                os.rename(staged, target)
        else:
            os.rename(staged, target)
    dataset = publishing / f"{name}.nc"
    if os.path.lexists(dataset):
        os.replace(dataset, out_dir / f"{name}.nc")
    removing = publishing.with_name(publishing.name.removesuffix(PUBLISHING_SUFFIX)
                                    + REMOVING_SUFFIX)
    os.rename(publishing, removing)  # done: what is left (the old NAME/) is garbage
    shutil.rmtree(removing)


def publish_set(staging: Path, out_dir: Path, name: str) -> None:
    """Publish the complete set staged in ``staging`` (``NAME/``, ``NAME.nc``) into ``out_dir``.

    ``staging/NAME/summary.json`` must already record ``dataset_sha256``. Other files
    at the top of ``staging`` are not part of a set and are refused.

    Raises
    ------
    OutputError
        A step the file system refused; the old set (or, past the swap of ``NAME/``,
        the new one, completed by the next run) stays readable.
    """
    extra = sorted(p.name for p in staging.iterdir() if p.name not in (name, f"{name}.nc"))
    if extra:
        raise OutputError(f"cannot publish {out_dir / name}: unexpected staged files {extra}")
    publishing = staging.with_name(staging.name.removesuffix(STAGING_SUFFIX) + PUBLISHING_SUFFIX)
    try:
        summary_hash = _summary_hash(staging / name)
        if summary_hash is None:
            raise FileNotFoundError(errno.ENOENT, "no summary.json staged",
                                    str(staging / name / "summary.json"))
        (staging / RECORD).write_text(json.dumps({"summary_sha256": summary_hash}))
        with _locked(out_dir):
            os.rename(staging, publishing)  # the set is complete: from here, rolled forward
            _roll_forward(publishing, out_dir, name)
    except OSError as err:
        raise OutputError(f"cannot write {out_dir / name}: {err.strerror or err}") from None


def _owner_alive(path: Path, name: str) -> bool:
    pid = path.name[len(name) + 2:].split(".", 1)[0]
    if not pid.isdigit():
        return True  # not one of ours: leave it
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except OSError:  # alive, another user's
        return True
    return True


def recover_publications(out_dir: Path, name: str) -> None:
    """Finish or discard what runs of ``name`` killed in ``out_dir`` left.

    A ``.NAME.PID.R.publishing`` directory of a process that is gone is rolled forward
    (its set was complete); a ``.NAME.PID.R.staging`` one is removed (the old set
    stays). Those of live processes are left alone.

    Raises
    ------
    OutputError
        The file system refused a step.
    """
    if not out_dir.is_dir():
        return
    try:
        with _locked(out_dir):
            for path in sorted(out_dir.glob(f".{name}.*{PUBLISHING_SUFFIX}")):
                if not _owner_alive(path, name):
                    _roll_forward(path, out_dir, name)
            for suffix in (STAGING_SUFFIX, REMOVING_SUFFIX):
                for path in sorted(out_dir.glob(f".{name}.*{suffix}")):
                    if not _owner_alive(path, name):
                        shutil.rmtree(path, ignore_errors=True)
    except (OSError, ValueError, KeyError) as err:
        message = getattr(err, "strerror", None) or str(err)
        raise OutputError(f"--out: cannot complete an interrupted publication of "
                          f"{out_dir / name}: {message}") from None


def read_result_set(out_dir: str | os.PathLike[str], name: str, *, tries: int = 50
                    ) -> tuple[dict, Path, BinaryIO]:
    """The summary of the set ``NAME`` in ``out_dir``, its directory and its dataset.

    A reader's side of the invariant: the set is ``DIR/NAME/`` with ``DIR/NAME.nc`` when
    the dataset's hash is the summary's ``dataset_sha256``; between the two steps of a
    publication the dataset (and, on a file system without an exchange, the
    directory) is the one waiting in ``DIR/.NAME.*.publishing/``. The dataset is
    hashed through the file it returns open, so a publication that moves it after
    the check cannot change what is read. If nothing matches (a publication completed
    while reading), read again.

    Returns
    -------
    summary, directory, dataset
        ``summary.json`` as a dict, the directory holding it, and the dataset open for
        reading at offset 0 (close it).

    Raises
    ------
    OutputError
        No consistent set after ``tries`` reads (no set, or one not written by a run
        that records ``dataset_sha256``).
    """
    out_dir = Path(out_dir)
    for _ in range(tries):
        waiting = sorted(out_dir.glob(f".{name}.*{PUBLISHING_SUFFIX}"))
        for directory in (out_dir / name, *(w / name for w in waiting)):
            try:
                summary = json.loads((directory / "summary.json").read_text())
                want = summary["dataset_sha256"]
            except (OSError, ValueError, KeyError, TypeError):
                continue
            for path in (out_dir / f"{name}.nc", *(w / f"{name}.nc" for w in waiting)):
                try:
                    fh = open(path, "rb")  # noqa: SIM115 - returned open
                except OSError:
                    continue
                if _sha256_of(fh) == want:
                    fh.seek(0)
                    return summary, directory, fh
                fh.close()
    raise OutputError(f"{out_dir / name}: no consistent result set (summary.json and "
                      f"{name}.nc with the dataset_sha256 it records)")
