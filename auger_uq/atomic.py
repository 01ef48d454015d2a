"""Atomic file writes: a temporary file in the target directory, then a rename.

Readers never see a partial file, and a failed or killed write leaves any
previous file intact. Every result file of the package goes through
:func:`atomic_write`.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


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
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
