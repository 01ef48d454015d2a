"""Input files read whole and once: regular files below a size limit, never a FIFO or device.

``auger-uq run /dev/zero`` would read until memory is gone and a FIFO without a writer
would block forever: :func:`open_input` opens without blocking (``O_NONBLOCK``, which
lets ``open`` of a FIFO return at once), refuses what ``fstat`` says is not a regular
file, and one larger than its limit, before reading a byte. :func:`read_input` reads the
file through that descriptor, so what was checked is what is read.
"""

from __future__ import annotations

import os
import stat
from typing import BinaryIO

from auger_uq._base.errors import InputError

__all__ = ["CSV_MAX_BYTES", "STUDY_MAX_BYTES", "open_input", "read_input"]

STUDY_MAX_BYTES = 1 << 20
"""Largest study file [bytes] (1 MiB; the largest committed one is a few kB)."""

CSV_MAX_BYTES = 256 << 20
"""Largest batch CSV [bytes] (256 MiB, about 5 million rows of a few columns; the rows are
held in memory several times over while they are solved and written)."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def open_input(path: str | os.PathLike[str], where: str, max_bytes: int) -> BinaryIO:
    """Open a regular file of at most ``max_bytes`` for reading (binary), without blocking.

    Parameters
    ----------
    path : path-like
        The file.
    where : str
        Starts every message (e.g. ``--batch: in.csv`` or the study file's path).
    max_bytes : int
        Size limit [bytes].

    Raises
    ------
    InputError
        ``WHERE: file not found``, ``WHERE: is a FIFO (valid: a regular file)``,
        ``WHERE: 2e+09 bytes, larger than the limit of 1048576``, or the reason the
        system refused.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise InputError(f"{where}: file not found") from None
    except OSError as err:
        raise InputError(f"{where}: cannot read: {err.strerror or err}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            endless = "" if stat.S_ISDIR(st.st_mode) else ", which could be read forever"
            raise InputError(f"{where}: is {_kind(st.st_mode)}{endless} (valid: a regular "
                             "file)")
        if st.st_size > max_bytes:
            raise InputError(f"{where}: {st.st_size} bytes, larger than the limit of "
                             f"{max_bytes} bytes (docs/limits.md)")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_input(path: str | os.PathLike[str], where: str, max_bytes: int, *,
               refuse_nul: bool = True) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (:func:`open_input`), read once.

    A file that grows past the limit while it is read is refused too.

    Raises
    ------
    InputError
        As :func:`open_input`; also, with ``refuse_nul``, ``WHERE: holds a NUL byte at
        offset N`` (no text input of the package may hold one: netCDF cannot store it).
    """
    with open_input(path, where, max_bytes) as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as err:
            raise InputError(f"{where}: cannot read: {err.strerror or err}") from None
    if len(data) > max_bytes:
        raise InputError(f"{where}: larger than the limit of {max_bytes} bytes "
                         "(docs/limits.md)")
    nul = data.find(b"\x00") if refuse_nul else -1
    if nul >= 0:
        raise InputError(f"{where}: holds a NUL byte at offset {nul} (valid: text without NUL)")
    return data
