"""Atomic file writes: a temporary file in the target directory, then a rename.

Readers never see a partial file, and a failed or killed write leaves any
previous file intact. Every result file of the package goes through
:func:`atomic_write`. :func:`check_target` refuses, before any work, a target
that is not a regular file or a new path (a FIFO, a device node, a symbolic
link, a directory): a rename would replace it.
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from auger_uq._base.errors import InputError

__all__ = ["OutputError", "atomic_write", "check_target", "probe_directory"]


class OutputError(InputError):
    """An output that cannot be written (the message names the path and the reason)."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def check_target(path: str | os.PathLike[str], what: str, *, directory: bool = False) -> None:
    """Refuse ``path`` unless it is new or of the kind a write would replace harmlessly.

    Parameters
    ----------
    path : path-like
        The file (or directory) an output will be written to.
    what : str
        Names the setting in the message (e.g. ``--out``).
    directory : bool
        True: ``path`` must be a directory (a symbolic link to one is fine) or
        new. False: a regular file that is not a symbolic link, or new.

    Raises
    ------
    OutputError
        ``what: PATH is a FIFO (valid: a regular file or a new path)``.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as err:
        raise OutputError(f"{what}: cannot write to {path}: {err.strerror or err}") from None
    if directory:
        if stat.S_ISDIR(st.st_mode) or (stat.S_ISLNK(st.st_mode) and path.is_dir()):
            return
        kind = "a regular file" if stat.S_ISREG(st.st_mode) else _kind(st.st_mode)
        raise OutputError(f"{what}: cannot write to {path}: it is {kind} (valid: a directory "
                          "or a new path)")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{what}: cannot write to {path}: it is {_kind(st.st_mode)}, which a "
                          "write would replace (valid: a regular file or a new path)")


def probe_directory(directory: str | os.PathLike[str], what: str) -> None:
    """Check that files can be created in ``directory`` or, if new, in its nearest parent.

    Nothing is left behind: no directory is created, and the probe file is removed.

    Raises
    ------
    OutputError
        The nearest existing ancestor is not a directory or not writable.
    """
    directory = Path(directory)
    existing = directory
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{what}: cannot write to {directory}: {existing} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".write_test.", suffix=".tmp", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f"{what}: cannot write to {directory}: {err.strerror or err}") from None


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> Path:
    """Call ``write(tmp)`` on a fresh temporary path beside ``path``, then move it over ``path``.

    Parameters
    ----------
    path : path-like
        Target file (its directory is created).
    write : callable
        Writes the whole content to the temporary path it is given.

    Returns
    -------
    pathlib.Path
        The written path (mode 0644).

    Raises
    ------
    OutputError
        The file system refused (no space, read-only, the target is a directory, ...),
        also when netCDF/HDF5 reports it as a ``RuntimeError`` (named "No space left on
        device" when less than :data:`LOW_SPACE_BYTES` are free): one line naming
        ``path``; the temporary file is removed and any previous file at ``path`` is
        intact.
    """
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as err:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise OutputError(f"cannot write {path}: {err.strerror or err}") from None
    except RuntimeError as err:  # netCDF4 and HDF5 report a failed write as RuntimeError
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        if not first.startswith(("NetCDF", "HDF")):
            raise
        raise OutputError(f"cannot write {path}: {_space_reason(path.parent) or first}"
                          ) from None
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise
    return path


LOW_SPACE_BYTES = 1 << 20
"""Free space [bytes] below which a library's vague write error is reported as a full disk."""


def _space_reason(directory: Path) -> str:
    """``No space left on device`` when ``directory``'s file system is (nearly) full, else ''."""
    try:
        st = os.statvfs(directory)
    except OSError:
        return ""
    if st.f_bavail * st.f_frsize < LOW_SPACE_BYTES or (st.f_files and st.f_favail == 0):
        return os.strerror(errno.ENOSPC)
    return ""


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))
