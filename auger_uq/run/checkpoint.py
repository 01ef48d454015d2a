"""Checkpoints of chunked model evaluations: one atomic file per chunk, found again by content.

:class:`ChunkCheckpoint` wraps the map-like callable of a run (``map(func, chunks)``,
results in order, as :func:`auger_uq.uq.evaluation.evaluate` calls it). Each chunk's
result is written to ``DIR/<key>.npz`` as soon as it comes back, the key being the
SHA-256 of the function's ``repr`` (a frozen dataclass such as
:class:`~auger_uq.scenario.zeta_model.ZetaModel` spells out every setting), the package
version and the chunk's shape, dtype and bytes. A resumed run reads back every chunk
whose file exists, whatever its position in the design, and evaluates only the
others; the results are the same arrays, so the dataset is identical to an
uninterrupted run's.

Why one file per chunk, and not appends to a single netCDF-4/HDF5 file: HDF5 has no
journal, so a ``kill -9`` during an append can leave the file's metadata half
written and the whole file, with every chunk checkpointed before, unreadable (1 of
20 kills of a netCDF4 appender that synced after every chunk, in a trial here:
"NetCDF: HDF error" on opening).
Here a chunk is written to a temporary file in the same directory and renamed over
its final name; a kill leaves at worst a stray ``*.tmp`` file, never a truncated
``.npz``. There is no ``fsync`` (4 ms a chunk, against 0.2 ms for the write and
15-160 ms for evaluating 64 rows): a process kill does not need it, and after a
power cut a file the disk lost is caught when read back (zip CRC, stored key,
shapes) and its chunk evaluated again. Content keys also make the lookup
independent of the order in which chunks complete and let several evaluations
(Saltelli and PCE designs, several soils or gravities) share one directory without
any index to keep consistent. The cost is one small file per chunk: about 800 files
of 33 kB for the largest committed study (``sobol_soil_I``, 256 rows of 8 gammas a
chunk); a write takes 0.2 ms, a read 0.3 ms, a key 6 us.
"""

from __future__ import annotations

import builtins
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from auger_uq import __version__
from auger_uq._base.atomic import OutputError, write_text_atomic
from auger_uq.model.params import InputError
from auger_uq.uq.evaluation import MapLike

__all__ = ["ChunkCheckpoint", "chunk_key"]

SUFFIX = ".npz"
META = "run.json"
"""File of a checkpoint directory recording the chunk size its chunks were cut with."""


def chunk_key(func: Callable[..., Any], chunk: np.ndarray, salt: str = "") -> str:
    """Content key of one chunk evaluation: SHA-256 of the function's repr and the rows.

    Parameters
    ----------
    func : callable
        The function the chunk is evaluated with; its ``repr`` must identify it
        completely (true of a frozen dataclass; a plain function's repr holds its
        memory address, so its chunks are never found again, which is safe).
    chunk : ndarray
        The rows (any shape and dtype).
    salt : str
        Extra text mixed into the key (default: none; the package version always is).
    """
    arr = np.ascontiguousarray(chunk)
    h = hashlib.sha256()
    for part in (repr(func), __version__, salt, str(arr.dtype), repr(arr.shape)):
        h.update(part.encode())
        h.update(b"\0")
    h.update(arr.tobytes())
    return h.hexdigest()


class ChunkCheckpoint:
    """A map-like callable that checkpoints each chunk's result to ``directory``.

    Parameters
    ----------
    directory : path
        Where the chunk files go (created on the first write).
    map : callable
        The inner ``map(func, chunks)`` that evaluates what is not checkpointed;
        results must come back in order (builtins.map, ``Executor.map``, the
        Dask map of :func:`auger_uq.run.pipeline.make_map`).
    resume : bool
        True: read back the chunks already checkpointed. False: evaluate every
        chunk (files from an earlier run are overwritten, not read, and stay
        available to a later ``resume`` until :meth:`remove`).
    chunk_size : int, optional
        Rows per chunk of the run, recorded in ``run.json``. Chunks are found again
        by content, so another chunk size finds none of them: with ``resume``, a
        directory holding chunks of another size is refused (:class:`InputError`)
        rather than silently evaluated again and deleted.

    Attributes
    ----------
    evaluated : int
        Chunks sent to the inner map so far.
    reused : int
        Chunks read back from a checkpoint file so far.

    Notes
    -----
    The function's results must be an ndarray or a tuple of ndarrays whose first
    axis has one entry per row of the chunk (as ``ZetaModel`` returns); a file
    whose key or shapes do not match, or that cannot be read, is ignored and
    the chunk is evaluated again.
    """

    def __init__(self, directory: str | os.PathLike[str],
                 map: MapLike = builtins.map, *, resume: bool = False,
                 chunk_size: int | None = None) -> None:
        self.directory = Path(directory)
        self.inner = map
        self.resume = bool(resume)
        self.chunk_size = chunk_size
        self._meta_written = False
        self.evaluated = 0
        self.reused = 0
        if self.resume and chunk_size is not None:
            self._check_chunk_size()

    def recorded_chunk_size(self) -> int | None:
        """The chunk size recorded in the directory (None: none recorded or unreadable)."""
        try:
            value = json.loads((self.directory / META).read_text()).get("chunk_size")
        except (OSError, ValueError, AttributeError):
            return None
        return value if isinstance(value, int) else None

    def _check_chunk_size(self) -> None:
        recorded = self.recorded_chunk_size()
        if recorded is not None and recorded != self.chunk_size and self.files():
            raise InputError(
                f"--chunk-size: the {len(self.files())} checkpointed chunks in "
                f"{self.directory} were cut with chunk_size {recorded}, got "
                f"{self.chunk_size}; none would be reused (valid: --chunk-size {recorded} "
                "with --resume, or no --resume to start over)")

    def __call__(self, func: Callable[..., Any], chunks: Iterable[np.ndarray]) -> Iterator[Any]:
        """Results of ``func`` on every chunk, in order (checkpointed, or evaluated and saved)."""
        chunks = [np.asarray(c) for c in chunks]
        keys = [chunk_key(func, c) for c in chunks]
        stored: dict[int, Any] = {}
        if self.resume:
            for i, (key, chunk) in enumerate(zip(keys, chunks, strict=True)):
                result = self._load(key, chunk.shape[0])
                if result is not None:
                    stored[i] = result
        todo = [c for i, c in enumerate(chunks) if i not in stored]
        return self._merge(func, keys, stored, todo, len(chunks))

    def _merge(self, func, keys, stored, todo, n) -> Iterator[Any]:
        fresh = iter(self.inner(func, todo)) if todo else iter(())
        for i in range(n):
            if i in stored:
                self.reused += 1
                yield stored.pop(i)
            else:
                result = next(fresh)
                self.evaluated += 1
                self._save(keys[i], result)
                yield result

    def path(self, key: str) -> Path:
        """The checkpoint file of a chunk key."""
        return self.directory / f"{key}{SUFFIX}"

    def files(self) -> list[Path]:
        """The checkpoint files now in the directory."""
        return sorted(self.directory.glob(f"*{SUFFIX}")) if self.directory.is_dir() else []

    def remove(self) -> None:
        """Delete the chunk files (and temporary files) and the directory if it is then empty."""
        if not self.directory.is_dir():
            return
        for f in self.directory.iterdir():
            if f.is_file() and (f.suffix == SUFFIX or f.name.endswith(".tmp") or f.name == META):
                f.unlink(missing_ok=True)
        for d in (self.directory, self.directory.parent):
            try:
                d.rmdir()
            except OSError:  # not empty (another study's checkpoints) or already gone
                break

    def _save(self, key: str, result: Any) -> None:
        parts = result if isinstance(result, tuple) else (result,)
        arrays = {f"r{j}": np.asarray(p) for j, p in enumerate(parts)}
        arrays["key"] = np.array(key)
        arrays["is_tuple"] = np.array(isinstance(result, tuple))
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            if self.chunk_size is not None and not self._meta_written:
                if self.recorded_chunk_size() != self.chunk_size:
                    write_text_atomic(self.directory / META,
                                      json.dumps({"chunk_size": self.chunk_size}))
                self._meta_written = True
            fd, tmp = tempfile.mkstemp(dir=self.directory, prefix=f".{key[:16]}.",
                                       suffix=".tmp")
        except OSError as err:  # no space, read-only: the run stops with one line
            raise OutputError(f"cannot write a checkpoint in {self.directory}: "
                              f"{err.strerror or err}") from None
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)
            os.replace(tmp, self.path(key))
        except OSError as err:
            Path(tmp).unlink(missing_ok=True)
            raise OutputError(f"cannot write the checkpoint {self.path(key)}: "
                              f"{err.strerror or err}") from None
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def _load(self, key: str, n_rows: int) -> Any | None:
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["key"]) != key:
                    return None
                parts = []
                j = 0
                while f"r{j}" in data.files:
                    parts.append(data[f"r{j}"])
                    j += 1
                is_tuple = bool(data["is_tuple"])
        except Exception:  # unreadable (e.g. a disk fault): evaluate the chunk again
            return None
        if not parts or any(p.ndim == 0 or p.shape[0] != n_rows for p in parts):
            return None
        return tuple(parts) if is_tuple else parts[0]
