"""Ctrl-C around compiled code: deferred to the gaps between bounded compiled calls.

A SIGINT that arrives while numba's parallel batch solver runs makes Python code that
the compiled code calls back into raise :class:`KeyboardInterrupt` inside it, which
ends in a ``SystemError`` or, with large calls, a segmentation fault (exit -11; seen
with ``auger-uq solve --batch`` of 1e5 rows and ``run`` with ``chunk_size`` 16384).
:func:`deferred_interrupt` installs a handler that only records the signal; the caller
makes calls of bounded size (:data:`MAX_SOLVES_PER_CALL` model solves, a fraction of a
second each) and calls the returned check between them, which raises a clean
:class:`KeyboardInterrupt` in Python code. :class:`BoundedCalls` applies this to any
``model(rows) -> array or tuple of arrays`` (the :class:`~auger_uq.scenario.zeta_model.ZetaModel`
of a study run).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["MAX_SOLVES_PER_CALL", "BoundedCalls", "Interrupts", "deferred_interrupt",
           "immediate_interrupt", "install_sigterm", "terminated"]

MAX_SOLVES_PER_CALL = 4096
"""Model solves per compiled call (about 0.05-0.2 s with mu(I) friction on two cores)."""


class Interrupts:
    """The SIGINTs recorded by :func:`deferred_interrupt`."""

    def __init__(self) -> None:
        self.count = 0

    @property
    def pending(self) -> bool:
        """Was Ctrl-C pressed (and not yet raised)?"""
        return self.count > 0

    def check(self) -> None:
        """Raise :class:`KeyboardInterrupt` if Ctrl-C was pressed."""
        if self.count:
            self.count = 0
            raise KeyboardInterrupt


_TERMINATED: list[int] = []
"""SIGTERMs received since :func:`install_sigterm` (their signal numbers)."""


def _terminate(signum: int, frame: object) -> None:
    """SIGTERM handler of :func:`install_sigterm`: what Ctrl-C does, recorded as SIGTERM."""
    _TERMINATED.append(signum)
    raise KeyboardInterrupt


def install_sigterm() -> None:
    """Handle SIGTERM like Ctrl-C (a :class:`KeyboardInterrupt`, deferred like SIGINT in
    :func:`deferred_interrupt`), in the main thread; :func:`terminated` tells them apart."""
    if threading.current_thread() is threading.main_thread():
        _TERMINATED.clear()
        signal.signal(signal.SIGTERM, _terminate)


def terminated() -> bool:
    """Was a SIGTERM received since :func:`install_sigterm`?"""
    return bool(_TERMINATED)


def _handled() -> list[int]:
    """The signals :func:`deferred_interrupt` defers here: SIGINT under Python's default
    handler, SIGTERM under :func:`install_sigterm`'s (none outside the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return []
    out = []
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        out.append(signal.SIGINT)
    if signal.getsignal(signal.SIGTERM) is _terminate:
        out.append(signal.SIGTERM)
    return out


@contextlib.contextmanager
def deferred_interrupt(*, raise_at_exit: bool = True) -> Iterator[Interrupts]:
    """Record SIGINT (and SIGTERM) instead of raising it; yield the record (``check()``
    raises it).

    Outside the main thread, or when SIGINT is ignored (a background job) or already
    handled by someone else than Python's default handler (an enclosing block),
    nothing is installed for it; SIGTERM is deferred when :func:`install_sigterm`
    handles it. On leaving the block the previous handlers are restored and, with
    ``raise_at_exit``, a recorded signal is raised as :class:`KeyboardInterrupt`.
    """
    record = Interrupts()
    signals = _handled()
    if not signals:
        yield record
        return

    def handler(signum: int, frame: object) -> None:
        if signum == signal.SIGTERM:
            _TERMINATED.append(signum)
        record.count += 1

    handler.deferring = True  # type: ignore[attr-defined]
    previous = {sig: signal.getsignal(sig) for sig in signals}
    for sig in signals:
        signal.signal(sig, handler)
    try:
        yield record
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
    if raise_at_exit:
        record.check()


@contextlib.contextmanager
def immediate_interrupt() -> Iterator[None]:
    """Let Ctrl-C (and SIGTERM) raise at once inside the block, even within
    :func:`deferred_interrupt`.

    For long pure-Python work (a scipy solve of a minute) called where interrupts are
    deferred: no compiled code runs in the block, so :class:`KeyboardInterrupt` is safe
    there. Outside the main thread, or when SIGINT is ignored, nothing changes; the
    previous handler is restored on leaving.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    changed = {}
    previous = signal.getsignal(signal.SIGINT)
    if previous not in (None, signal.SIG_IGN):
        changed[signal.SIGINT] = (previous, signal.default_int_handler)
    previous = signal.getsignal(signal.SIGTERM)
    if getattr(previous, "deferring", False):  # deferred_interrupt's, over install_sigterm's
        changed[signal.SIGTERM] = (previous, _terminate)
    for sig, (_, raising) in changed.items():
        signal.signal(sig, raising)
    try:
        yield
    finally:
        for sig, (old, _) in changed.items():
            signal.signal(sig, old)


@dataclass(frozen=True)
class BoundedCalls:
    """``model`` called on slices of at most ``max_solves`` solves, Ctrl-C checked between.

    Parameters
    ----------
    model : callable
        ``model(rows) -> ndarray or tuple of ndarrays``, one entry per row along the
        first axis. If it has a ``gamma`` attribute, each row is ``len(gamma)`` solves.
    max_solves : int
        Largest number of solves per call of ``model``.
    """

    model: Callable[[np.ndarray], Any]
    max_solves: int = MAX_SOLVES_PER_CALL

    def rows_per_call(self) -> int:
        """Design rows per call of ``model`` (at least one)."""
        per_row = len(getattr(self.model, "gamma", ()) or (1,))
        return max(1, self.max_solves // per_row)

    def __call__(self, rows: np.ndarray) -> Any:
        """``model(rows)``, computed slice by slice and concatenated."""
        rows = np.asarray(rows)
        step = self.rows_per_call()
        if rows.shape[0] <= step:
            with deferred_interrupt():
                return self.model(rows)
        parts = []
        with deferred_interrupt() as interrupts:
            for start in range(0, rows.shape[0], step):
                interrupts.check()
                parts.append(self.model(rows[start:start + step]))
        if isinstance(parts[0], tuple):
            return tuple(np.concatenate(p) for p in zip(*parts, strict=True))
        return np.concatenate(parts)
