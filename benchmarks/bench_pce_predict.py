"""PCE evaluation: the BLAS bilinear form against the term-by-term compiled loop.

The surrogate's Monte Carlo (indices on the truncated prior) evaluates the
PCE on millions of rows, so its speed sets how small the surrogate's
half-widths can be made. The baseline is the previous evaluator: a numba loop
over rows (parallel) and terms, each term a product of one univariate value
per input. Both run here on the same rows, alternately, and the script prints
the median times, their ratio and the largest difference relative to the
output's scale.

Run from the repository root: ``python benchmarks/bench_pce_predict.py``.
"""

from __future__ import annotations

import time

import numba
import numpy as np
from threadpoolctl import threadpool_limits

from auger_uq.scenario.priors import default_priors
from auger_uq.uq.pce import PCESettings, fit_pce


@numba.njit(parallel=True, cache=True)
def _term_loop(phi, alpha, coef):  # pragma: no cover - compiled baseline
    k, n, _ = phi.shape
    out = np.zeros((n, coef.shape[0]))
    for i in numba.prange(n):
        for a in range(alpha.shape[0]):
            psi = 1.0
            for d in range(k):
                psi *= phi[d, i, alpha[a, d]]
            for o in range(coef.shape[0]):
                out[i, o] += coef[o, a] * psi
    return out


def _phi(fit, x):
    from numpy.polynomial import chebyshev

    b = fit.basis
    t = (x - b.centre) / b.scale
    return np.stack([chebyshev.chebvander(t[:, d], c.shape[1] - 1) @ c.T
                     for d, c in enumerate(b.chebyshev)])


def main(n_rows: int = 1 << 20, degree: int = 10, n_out: int = 3, rounds: int = 5) -> None:
    inputs = list(default_priors("II").values())
    rng = np.random.default_rng(0)
    lo = np.array([i.distribution.ppf(0.0) for i in inputs])
    hi = np.array([i.distribution.ppf(1.0) for i in inputs])
    x_fit = lo + (hi - lo) * rng.random((4096, len(inputs)))
    y = np.stack([np.sin(x_fit @ rng.normal(size=len(inputs))) for _ in range(n_out)], axis=1)
    fit = fit_pce(x_fit, y, inputs, PCESettings(method="regression", degrees=(degree,),
                                                 n_samples=4096, n_bootstrap=0),
                  weights=np.full(4096, 1 / 4096), valid=np.ones(y.shape, bool), seed=rng)
    x = lo + (hi - lo) * rng.random((n_rows, len(inputs)))
    phi = _phi(fit, x)
    alpha, coef = np.ascontiguousarray(fit.basis.alpha), np.ascontiguousarray(fit.coefficients)
    _term_loop(phi[:, :10], alpha, coef)  # compile
    t_old, t_new = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        y_old = _term_loop(phi, alpha, coef)
        t_old.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        y_new = fit.predict(x)
        t_new.append(time.perf_counter() - t0)
    diff = float(np.max(np.abs(y_new - y_old)) / np.max(np.abs(y_old)))
    m_old, m_new = float(np.median(t_old)), float(np.median(t_new))
    print(f"{n_rows} rows, {len(inputs)} inputs, degree {degree} ({alpha.shape[0]} terms), "
          f"{n_out} outputs, {rounds} rounds")
    print(f"term loop (numba, baseline): median {m_old:.3f} s "
          f"({n_rows / m_old / 1e6:.2f} M rows/s)")
    print(f"bilinear (BLAS), with the basis: median {m_new:.3f} s "
          f"({n_rows / m_new / 1e6:.2f} M rows/s)")
    print(f"ratio baseline / project: {m_old / m_new:.1f}x; max relative difference {diff:.1e}")
    # the blocks of rows on threads, BLAS on one thread as in run_uq: 1 thread against all
    threads = numba.get_num_threads()
    times: dict[int, list[float]] = {1: [], threads: []}
    outs: dict[int, np.ndarray] = {}
    with threadpool_limits(limits=1, user_api="blas"):
        for _ in range(rounds):
            for n in times:
                numba.set_num_threads(n)
                t0 = time.perf_counter()
                outs[n] = fit.predict(x)
                times[n].append(time.perf_counter() - t0)
    numba.set_num_threads(threads)
    one, many = (float(np.median(times[n])) for n in (1, threads))
    print(f"blocks on 1 thread: median {one:.3f} s; on {threads}: median {many:.3f} s; ratio "
          f"{one / many:.2f}x; identical bits: {np.array_equal(outs[1], outs[threads])}")


if __name__ == "__main__":
    main()
