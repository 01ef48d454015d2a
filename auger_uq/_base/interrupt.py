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
           "immediate_interrupt"]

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


@contextlib.contextmanager
def deferred_interrupt(*, raise_at_exit: bool = True) -> Iterator[Interrupts]:
    """Record SIGINT instead of raising it; yield the record (``check()`` raises it).

    Outside the main thread, or when SIGINT is ignored (a background job) or already
    handled by someone else than Python's default handler (an enclosing block),
    nothing is installed. On leaving the block the previous handler is restored and,
    with ``raise_at_exit``, a recorded signal is raised as :class:`KeyboardInterrupt`.
    """
    record = Interrupts()
    installed = (threading.current_thread() is threading.main_thread()
                 and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if not installed:
        yield record
        return

    def handler(signum: int, frame: object) -> None:
        record.count += 1

    signal.signal(signal.SIGINT, handler)
    try:
        yield record
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if raise_at_exit:
        record.check()


@contextlib.contextmanager
def immediate_interrupt() -> Iterator[None]:
    """Let Ctrl-C raise at once inside the block, even within :func:`deferred_interrupt`.

    For long pure-Python work (a scipy solve of a minute) called where interrupts are
    deferred: no compiled code runs in the block, so :class:`KeyboardInterrupt` is safe
    there. Outside the main thread, or when SIGINT is ignored, nothing changes; the
    previous handler is restored on leaving.
    """
    previous = (signal.getsignal(signal.SIGINT)
                if threading.current_thread() is threading.main_thread() else None)
    if previous is None or previous is signal.SIG_IGN:
        yield
        return
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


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
