"""Evaluate a model on a design: unique rows only, in chunks, through a ``map``-like callable.

Rows of a design that differ only in the noise column (e.g. Saltelli's
``AB_noise`` and ``A``) need a single model solve: the model is evaluated on
the unique rows of the non-noise columns, the solution is scattered back, and
the noise is applied afterwards. Parallelism comes from outside: ``map`` may
be :func:`builtins.map`, ``executor.map`` of a
:class:`concurrent.futures.Executor`, or a Dask client's equivalent; the
model must then be picklable.
"""

from __future__ import annotations

import builtins
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auger_uq._base.status import valid_result
from auger_uq.uq.noise import NoiseModel

__all__ = ["Evaluation", "MapLike", "Model", "evaluate"]

Model = Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.integer]]]
"""``model(X (n, k_model)) -> (zeta (n, n_gamma), status (n, n_gamma) int)``."""

MapLike = Callable[..., Iterable]
"""``map(function, iterable)`` returning results in order."""


@dataclass(frozen=True)
class Evaluation:
    """Model outputs on every design row.

    Attributes
    ----------
    zeta : ndarray, shape (sample, gamma)
        Noise-free model output, as returned by the model [-].
    zeta_obs : ndarray, shape (sample, gamma), or None
        With measurement noise applied (None without a noise model) [-].
    status : ndarray of int, shape (sample, gamma)
        Status codes returned by the model (:class:`auger_uq._base.status.Status`).
    valid : ndarray of bool, shape (sample, gamma)
        ``status == 0`` and ``zeta`` finite.
    n_rows : int
        Design rows.
    n_solves : int
        Model solves actually performed (unique non-noise rows).
    """

    zeta: NDArray[np.float64]
    zeta_obs: NDArray[np.float64] | None
    status: NDArray[np.int64]
    valid: NDArray[np.bool_]
    n_rows: int
    n_solves: int

    @property
    def n_saved(self) -> int:
        """Model solves saved by reusing rows that differ only in the noise column."""
        return self.n_rows - self.n_solves


def _chunks(x: NDArray[np.float64], size: int) -> Iterator[NDArray[np.float64]]:
    for start in range(0, x.shape[0], size):
        yield x[start : start + size]


def evaluate(
    model: Model,
    design: ArrayLike,
    *,
    noise: NoiseModel | None = None,
    noise_column: int | None = None,
    map: MapLike = builtins.map,
    chunk_size: int = 256,
    unique: bool = True,
) -> Evaluation:
    """Evaluate ``model`` on the unique non-noise rows of ``design`` and apply the noise.

    Parameters
    ----------
    model : callable
        ``model(X) -> (zeta, status)`` with ``X`` of shape (n, k_model) in the
        order of the non-noise design columns [physical units], ``zeta`` of
        shape (n, n_gamma) [-] and integer ``status`` of the same shape.
    design : array_like, shape (sample, parameter)
        Design points [physical units].
    noise : NoiseModel, optional
        If given, the ``noise_column`` holds the standardised noise ``e`` and
        ``zeta_obs = noise.apply(zeta, e)`` is returned.
    noise_column : int, optional
        Column of ``e`` (default: the last column when ``noise`` is given).
    map : callable
        ``map(model, chunks)``; results must come back in order.
    chunk_size : int
        Rows per model call.
    unique : bool
        Solve only the unique non-noise rows (False: the caller knows they
        are unique, and the sort is skipped).

    Returns
    -------
    Evaluation
    """
    x = np.asarray(design, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"design: expected shape (sample, parameter), got {x.shape}")
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ValueError(f"chunk_size: must be an int >= 1, got {chunk_size!r}")
    if noise is not None and noise_column is None:
        noise_column = x.shape[1] - 1
    if noise is None and noise_column is not None:
        raise ValueError("noise_column: given without a noise model")
    drop = None if noise_column is None else noise_column % x.shape[1]
    keep = [j for j in range(x.shape[1]) if j != drop]
    model_x = x[:, keep]
    if unique:
        rows, inverse = np.unique(model_x, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
    else:
        rows, inverse = model_x, np.arange(model_x.shape[0])
    unique = rows
    results = list(map(model, _chunks(unique, chunk_size)))
    if len(results) == 0:
        raise ValueError("design: has no rows")
    zeta_parts, status_parts = [], []
    for (z, s), chunk in zip(results, _chunks(unique, chunk_size), strict=True):
        z, s = np.asarray(z, dtype=float), np.asarray(s)
        if z.ndim != 2 or z.shape[0] != chunk.shape[0] or s.shape != z.shape:
            raise ValueError(
                f"model: must return zeta and status of shape ({chunk.shape[0]}, n_gamma), "
                f"got {z.shape} and {s.shape}"
            )
        if not np.issubdtype(s.dtype, np.integer):
            raise ValueError(f"model: status must be an integer array, got dtype {s.dtype}")
        zeta_parts.append(z)
        status_parts.append(s.astype(np.int64))
    zeta = np.concatenate(zeta_parts)[inverse]
    status = np.concatenate(status_parts)[inverse]
    valid = valid_result(zeta, status)
    zeta_obs = None if noise is None else noise.apply(zeta, x[:, noise_column])
    return Evaluation(
        zeta=zeta,
        zeta_obs=zeta_obs,
        status=status,
        valid=valid,
        n_rows=x.shape[0],
        n_solves=unique.shape[0],
    )
