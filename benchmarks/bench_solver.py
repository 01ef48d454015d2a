"""Batch solver against the plain per-sample scipy loop: speed, accuracy, scaling, memory.

Run::

    .venv/bin/python benchmarks/bench_solver.py            # full benchmark (~2 min)
    .venv/bin/python benchmarks/bench_solver.py --memory   # also peak memory for 1e6 samples
    .venv/bin/python benchmarks/bench_solver.py --tail-profile-only   # where the steps go (~30 s)
    .venv/bin/python benchmarks/bench_solver.py --cache-only   # first run compiles, second loads

The 1000 accuracy samples follow issue 3: mu_s, mu_0, I_0 within +-20 % of a preset,
eta within 0.5x-1.5x, gamma log-uniform in [1.5, 100], soil I or II at random, both
friction laws. mu_2 is scaled with mu_s (mu_2 / mu_s kept at the preset's ratio) so that
mu_2 >= mu_s holds. The reference is the plain solver at rtol 1e-10 (cached in
``benchmarks/reference_zeta.npz``; ``--recompute`` rebuilds it). Only samples inside the
model's domain (status ok) count for the accuracy figure.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import SOILS, Drive
from auger_uq.model.solver import SolverOptions, solve

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "reference_zeta.npz"
FRICTIONS = ("constant", "mu_i")


def draw_samples(n: int = 1000, seed: int = 0) -> dict[str, np.ndarray]:
    """The benchmark's random samples (see the module docstring)."""
    rng = np.random.default_rng(seed)
    soil = rng.choice(np.array(["I", "II"]), n)
    base = {k: np.array([getattr(SOILS[s], k) for s in soil]) for k in
            ("mu_s", "mu_0", "mu_2", "eta", "I_0")}
    mu_s = base["mu_s"] * rng.uniform(0.8, 1.2, n)
    return {
        "soil": soil,
        "gamma": np.exp(rng.uniform(np.log(1.5), np.log(100.0), n)),
        "mu_s": mu_s,
        "mu_0": base["mu_0"] * rng.uniform(0.8, 1.2, n),
        "mu_2": base["mu_2"] * mu_s / base["mu_s"],
        "eta": base["eta"] * rng.uniform(0.5, 1.5, n),
        "I_0": base["I_0"] * rng.uniform(0.8, 1.2, n),
    }


def _plain_one(args: tuple) -> tuple[float, int, float]:
    """One sample by the plain route; returns zeta, status and wall time [s]."""
    row, friction, options = args
    soil = SOILS[row["soil"]].with_(mu_s=row["mu_s"], mu_0=row["mu_0"], mu_2=row["mu_2"],
                                     eta=row["eta"], I_0=row["I_0"])
    t0 = time.perf_counter()
    sol = solve(soil, Drive.from_gamma(row["gamma"]), friction=friction, options=options)
    return sol.zeta, int(sol.status), time.perf_counter() - t0


def naive_solve(row: dict, rtol: float = 1e-6, atol: float = 1e-9) -> tuple[float, float]:
    """The plain route as the issue describes it: solve_ivp with a Python right-hand side
    that finds P by ``scipy.optimize.brentq`` and Fr by ``scipy.integrate.quad`` of the
    pointwise stresses along the channel (mu(I) at every quadrature point).

    Returns zeta and the wall time [s]. Same start, domain and tolerances as the plain loop.
    """
    import math

    from scipy.integrate import quad, solve_ivp
    from scipy.optimize import brentq

    from auger_uq.model import physics as ph
    from auger_uq.model.params import Geometry

    geo = Geometry()
    soil = SOILS[row["soil"]].with_(mu_s=row["mu_s"], mu_0=row["mu_0"], mu_2=row["mu_2"],
                                     eta=row["eta"], I_0=row["I_0"])
    drive = Drive.from_gamma(row["gamma"])
    v, omega, g, lam = drive.penetration_speed, drive.rotation_rate, 9.81, geo.pitch
    rho, mu_s, mu_0, mu_2, eta, i_0 = (soil.rho, soil.mu_s, soil.mu_0, soil.mu_2, soil.eta,
                                       soil.I_0)
    rbar, beta, xi, s_o, s_i, _ = ph.helix_geometry(geo.r_i, eta, geo.pitch)
    sb, cb = math.sin(beta), math.cos(beta)
    u_xi = ph.normal_velocity(omega, rbar, beta, v)

    def fr_of(pressure, length, u_s):
        theta = math.atan2(u_xi, u_s)
        speed = math.hypot(u_s, u_xi)
        u_h = u_xi * sb - u_s * cb
        p_c = rho * eta * u_h * u_h / rbar
        d = -math.expm1(-length / lam)

        def integrand(s):
            p = pressure * (-math.expm1(-(length - s) / lam)) / d
            sig1 = p + p_c
            i_num = ph.inertial_number(speed, sig1, rho, soil.n_band)
            mu = mu_2 if math.isinf(i_num) else ph.mu_of_inertial_number(i_num, mu_s, mu_2, i_0)
            sig2 = p + rho * g * geo.pitch * cb * cb + mu * sig1 * math.sin(theta) * xi / eta
            return (xi * (-math.cos(theta) * mu * sig1 - mu_0 * p)
                    + eta * (-mu_0 * sig2 - mu_0 * p))

        return quad(integrand, 0.0, length, epsabs=0.0, epsrel=1e-8, limit=100)[0]

    def rhs(h, y):
        u, x = y
        u_s = ph.streamwise_velocity(u * v, v, omega, rbar, beta, s_i, s_o)
        h_i, length = h - x, h / sb
        a0 = h_i * s_o + h * s_i / sb
        c2 = (h / sb) * rho * s_i * (h_i * g - v * v * u * (1.0 - u))
        b0 = h_i * rho * s_o * (h * g + v * u_s / sb)

        def resid(p):
            return p * a0 - (b0 - h_i * fr_of(p, length, u_s)) - c2

        lo, hi = -1e3, 1e3
        while resid(lo) > 0:
            lo *= 10
        while resid(hi) < 0:
            hi *= 10
        pressure = brentq(resid, lo, hi, xtol=1e-9, rtol=1e-10)
        return [g / (v * v) - (pressure / rho + v * v * u * (1.0 - u)) / (v * v * h_i), u]

    gamma = row["gamma"]
    h0 = 1e-7
    u0 = ph.inner_start_ratio(gamma, beta, s_o, s_i)
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (h0, 1.0), [u0, u0 * h0], method="LSODA", rtol=rtol, atol=atol)
    return 1.0 - sol.y[1, -1], time.perf_counter() - t0


def _rows(samples: dict[str, np.ndarray], idx) -> list[dict]:
    return [{k: (str(v[i]) if k == "soil" else float(v[i])) for k, v in samples.items()}
            for i in idx]


def _digest(samples: dict[str, np.ndarray]) -> str:
    # The values' bytes (float64, soil names as UTF-8), not their str() forms, whose
    # padding changes between numpy versions.
    h = hashlib.sha256()
    for k in sorted(samples):
        values = np.asarray(samples[k])
        if values.dtype.kind in "US":
            h.update(",".join(values.tolist()).encode())
        else:
            h.update(values.astype(np.float64).tobytes())
    return h.hexdigest()[:16]


def reference(samples: dict[str, np.ndarray], recompute: bool) -> dict[str, np.ndarray]:
    """zeta_ref and status per friction law from the plain solver at rtol 1e-10 (cached)."""
    digest = _digest(samples)
    if REFERENCE.exists() and not recompute:
        data = np.load(REFERENCE)
        if str(data["digest"]) == digest:
            return {k: data[k] for k in data.files}
    opts = SolverOptions(rtol=1e-10, atol=1e-13)
    out: dict[str, np.ndarray] = {"digest": np.array(digest)}
    rows = _rows(samples, range(samples["gamma"].size))
    with ProcessPoolExecutor(max_workers=os.cpu_count()) as pool:
        for fr in FRICTIONS:
            res = list(pool.map(_plain_one, [(r, fr, opts) for r in rows], chunksize=8))
            out[f"zeta_{fr}"] = np.array([r[0] for r in res])
            out[f"status_{fr}"] = np.array([r[1] for r in res])
    np.savez(REFERENCE, **out)
    return out


ROUNDS = 5
"""Paired plain/batch timing rounds per plain-loop setting."""

PROFILE_DEPTHS = np.geomspace(1e-6, 1.0, 31)
"""Depths [m] (fractions of H = 1 m) at which the tail profile reads the path."""
TAIL_U = 0.01
"""The tail starts where u = u_i/v stays within this of its value at H [-]."""
GAMMA_BANDS = (1.5, 3.0, 10.0, 30.0, 100.0)


def _path_at(samples, idx, friction, depth):
    """Steps, u and zeta of the default batch path at ``depth`` [m] < H = 1 m.

    Solving to ``depth`` with atol_x scaled by H / depth keeps every absolute
    tolerance of the run to H (atol_x H [m], atol_u, rtol), so the kernel takes the
    same steps up to ``depth`` and only clips the last one there: n_steps is the
    number of steps the run to H spends above ``depth`` (plus that clipped one).
    """
    opts = BatchOptions(atol_x=BatchOptions().atol_x / depth)
    return solve_batch(samples["gamma"][idx], soil=samples["soil"][idx],
                       mu_s=samples["mu_s"][idx], mu_0=samples["mu_0"][idx],
                       mu_2=samples["mu_2"][idx], eta=samples["eta"][idx],
                       I_0=samples["I_0"][idx], friction=friction, depth=depth, options=opts)


def tail_profile(samples: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> None:
    """Print how the steps of the default batch path split between the transient and
    the approach to the steady state (issue 24 item 4), per friction law, soil and
    gamma band, over the benchmark rows inside the domain (status ok).

    The tail of a row starts at the shallowest profile depth from which |u(h) - u(H)|
    <= TAIL_U at every deeper profile depth. Printed: median steps to H, median steps
    in the tail, share of all steps in the tail, median tail start [m], median change
    of zeta over the tail |zeta(H) - zeta(h_tail)| (what a closure at the tail start
    has to predict), median |u(H) - (1 - zeta_s)| (the distance from the steady point
    still left at H, rows with 0 < zeta_s < 1); per soil, the share of all right-hand
    sides in the tail and the speed-up a tail at no cost would give, 1 / (1 - share).
    """
    print(f"tail profile (default options; tail: |u(h) - u(H)| <= {TAIL_U}; "
          f"{PROFILE_DEPTHS.size} depths 1e-6..1 m)")
    for fr in FRICTIONS:
        for soil in ("I", "II"):
            idx = np.flatnonzero((samples["soil"] == soil) & (ref[f"status_{fr}"] == 0))
            paths = [_path_at(samples, idx, fr, d) for d in PROFILE_DEPTHS[:-1]]
            full = _batch(samples, idx, fr)
            steps = np.array([p.n_steps for p in paths] + [full.n_steps]).T
            rhs = np.array([p.n_rhs for p in paths] + [full.n_rhs]).T
            u = np.array([p.u_i_over_v_end for p in paths] + [full.u_i_over_v_end]).T
            zeta = np.array([p.zeta for p in paths] + [full.zeta]).T
            near = np.abs(u - u[:, -1:]) <= TAIL_U
            # first index from which every deeper depth is near
            start = near.shape[1] - np.argmin(near[:, ::-1], axis=1)
            start[near.all(axis=1)] = 0
            start = np.minimum(start, near.shape[1] - 1)
            rows = np.arange(idx.size)
            tail_steps = steps[:, -1] - steps[rows, start]
            tail_rhs = rhs[:, -1] - rhs[rows, start]
            d_zeta = np.abs(zeta[:, -1] - zeta[rows, start])
            zs = full.zeta_steady
            gap = np.abs(u[:, -1] - (1.0 - zs))
            gamma = samples["gamma"][idx]
            for lo, hi in zip(GAMMA_BANDS[:-1], GAMMA_BANDS[1:], strict=True):
                m = (gamma >= lo) & (gamma < hi)
                if not m.any():
                    continue
                line = (zs > 0) & (zs < 1) & m
                gap_txt = f"{np.median(gap[line]):.1e}" if line.any() else "no row"
                print(f"[{fr}] Soil-{soil} gamma {lo:g}-{hi:g} ({m.sum()} rows): steps "
                      f"{np.median(steps[m, -1]):.0f}, in the tail {np.median(tail_steps[m]):.0f} "
                      f"({tail_steps[m].sum() / steps[m, -1].sum():.0%} of all), tail from "
                      f"{np.median(PROFILE_DEPTHS[start[m]]):.1e} m, zeta change in the tail "
                      f"{np.median(d_zeta[m]):.1e}, |u(H) - (1 - zeta_s)| {gap_txt}")
            share = tail_rhs.sum() / rhs[:, -1].sum()
            print(f"[{fr}] Soil-{soil} all {idx.size} rows: {share:.0%} of the right-hand sides "
                  f"in the tail, so a tail that cost nothing would give at most "
                  f"{1.0 / (1.0 - share):.2f}x samples/s")


def _batch(samples, idx, friction, options=None):
    return solve_batch(samples["gamma"][idx], soil=samples["soil"][idx],
                       mu_s=samples["mu_s"][idx], mu_0=samples["mu_0"][idx],
                       mu_2=samples["mu_2"][idx], eta=samples["eta"][idx],
                       I_0=samples["I_0"][idx], friction=friction, options=options)


def compile_time() -> list[tuple[float, int, int, int]]:
    """First calls in two fresh processes sharing an empty numba cache directory.

    The first process compiles (and writes the cache), the second should load it. For
    each: (time of the imports and first solves [s], "compiling" lines it printed,
    kernels numba wrote to the cache, kernels it loaded from it), the last two from
    numba's ``NUMBA_DEBUG_CACHE`` log: a second process that wrote any has recompiled.
    """
    code = ("import time; t=time.perf_counter(); from auger_uq.model.batch import solve_batch; "
            "solve_batch([4.0], friction='mu_i'); solve_batch([4.0], friction='constant'); "
            "solve_batch([8.0], soil='I', torque=True); print(time.perf_counter()-t)")
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, NUMBA_DEBUG_CACHE="1")
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               check=True, env=env)
            log = r.stdout + r.stderr
            out.append((float(r.stdout.strip().splitlines()[-1]),
                        r.stderr.count("compiling the batch solver"),
                        log.count("[cache] data saved"), log.count("[cache] data loaded")))
    return out


def _print_compile_time() -> None:
    for k, (sec, said, saved, loaded) in enumerate(compile_time()):
        print(f"{('first', 'second')[k]} fresh process (NUMBA_CACHE_DIR empty before the first): "
              f"{sec:.2f} s to the first solves, 'compiling' lines {said}, kernels compiled "
              f"and saved {saved}, loaded from the cache {loaded}")


def peak_memory(n: int) -> float:
    """Peak resident memory [MiB] of a fresh process solving n constant-friction samples."""
    code = (
        "import numpy as np, resource; from auger_uq.model.batch import solve_batch; "
        f"g=np.exp(np.random.default_rng(1).uniform(np.log(1.5),np.log(100),{n})); "
        "r=solve_batch(g, soil='II', friction='constant'); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss/1024, (r.status==0).mean())"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(r.stdout.split()[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="accuracy samples")
    ap.add_argument("--n-plain", type=int, default=200, help="samples timed by the plain loop")
    ap.add_argument("--recompute", action="store_true", help="rebuild the cached reference")
    ap.add_argument("--memory", action="store_true", help="peak memory for 1e6 samples")
    ap.add_argument("--tail-profile-only", action="store_true",
                    help="print only the tail profile (where the steps go)")
    ap.add_argument("--cache-only", action="store_true",
                    help="print only the first-run check (compiling, then the numba cache)")
    ap.add_argument("--n-naive", type=int, default=6,
                    help="samples timed by the naive route (quad + brentq in the RHS)")
    args = ap.parse_args()
    if args.cache_only:
        _print_compile_time()
        return
    samples = draw_samples(args.n)
    t0 = time.perf_counter()
    ref = reference(samples, args.recompute)
    print(f"reference (plain solver, rtol 1e-10): {time.perf_counter() - t0:.1f} s "
          f"(cached in {REFERENCE.name})")
    tail_profile(samples, ref)
    if args.tail_profile_only:
        return
    _print_compile_time()
    idx = np.arange(args.n)
    # The plain loop at rtol 1e-6 (its error is then about that of the batch solver),
    # once with the reference solver's 24-node friction quadrature and once with the
    # batch solver's 6 nodes (same discretisation of the friction integral).
    plain_opts = {
        24: SolverOptions(method="LSODA", rtol=1e-6, atol=1e-9, n_quadrature=24),
        6: SolverOptions(method="LSODA", rtol=1e-6, atol=1e-9, n_quadrature=6),
    }
    sub = idx[: args.n_plain]
    print(f"batch: median of 5 runs over the {args.n} samples; plain loop: one pass over the "
          f"first {sub.size} samples, samples/s = count / total time (median time also shown); "
          f"paired rounds: plain loop on a fifth of them, then the batch solver on the same "
          f"samples tiled, ratio per round")
    for fr in FRICTIONS:
        ok = ref[f"status_{fr}"] == 0
        _batch(samples, idx[:8], fr)  # warm-up
        times = []
        for _ in range(5):
            t = time.perf_counter()
            res = _batch(samples, idx, fr)
            times.append(time.perf_counter() - t)
        batch_rate = args.n / statistics.median(times)
        err = np.abs(res.zeta - ref[f"zeta_{fr}"])[ok & (res.status == 0)]
        agree = np.mean(res.status == ref[f"status_{fr}"])
        print(f"[{fr}] in-domain samples: {ok.sum()}/{args.n}; status agreement {agree:.3f}")
        print(f"[{fr}] batch: {batch_rate:8.0f} samples/s (median of 5; spread "
              f"{args.n / max(times):.0f}-{args.n / min(times):.0f}), max |zeta-zeta_ref| = "
              f"{err.max():.2e}, median steps {np.median(res.n_steps):.0f}, "
              f"median rhs {np.median(res.n_rhs):.0f}")
        for nq, opts in plain_opts.items():
            plain, ratios = [], []
            for part in np.array_split(sub, ROUNDS):
                # A round: the plain loop over a fifth of the subset, then the batch solver on
                # the same samples (tiled to ~1000), back to back, so that both see the same
                # machine load; the ratio is taken per round and its median reported.
                t_plain = time.perf_counter()
                part_res = [_plain_one((r, fr, opts)) for r in _rows(samples, part)]
                t_plain = time.perf_counter() - t_plain
                plain += part_res
                tiled = np.tile(part, max(1, args.n // part.size))
                t_b = time.perf_counter()
                _batch(samples, tiled, fr)
                t_b = time.perf_counter() - t_b
                ratios.append((tiled.size / t_b) / (part.size / t_plain))
            plain_t = np.array([p[2] for p in plain])
            plain_rate = plain_t.size / plain_t.sum()
            plain_err = np.nanmax(np.abs(np.array([p[0] for p in plain])
                                         - ref[f"zeta_{fr}"][sub])[ok[sub]])
            print(f"[{fr}] plain scipy loop (LSODA rtol 1e-6, {nq} quadrature nodes): "
                  f"{plain_rate:8.2f} samples/s (median time {np.median(plain_t) * 1e3:.1f} ms), "
                  f"max error {plain_err:.2e}; ratio batch/plain: {batch_rate / plain_rate:.0f} "
                  f"(rates above); paired rounds: median {statistics.median(ratios):.0f}, "
                  f"range {min(ratios):.0f}-{max(ratios):.0f} ({ROUNDS} rounds)")
        if fr == "mu_i" and args.n_naive > 0:
            ok_idx = [i for i in sub if ok[i]][: args.n_naive]
            naive = [naive_solve(r) for r in _rows(samples, ok_idx)]
            naive_t = statistics.median(t for _, t in naive)
            naive_err = max(abs(z - ref["zeta_mu_i"][i]) for (z, _), i in
                            zip(naive, ok_idx, strict=True))
            print(f"[mu_i] naive plain route (quad + brentq in a Python RHS, LSODA rtol 1e-6, "
                  f"{len(ok_idx)} samples): {1.0 / naive_t:8.2f} samples/s (median time "
                  f"{naive_t * 1e3:.0f} ms), max error {naive_err:.2e}")
            print(f"[mu_i] ratio batch/naive plain route: {batch_rate * naive_t:.0f}")
    rng = np.random.default_rng(5)
    g = np.exp(rng.uniform(np.log(1.5), np.log(100.0), 8000))
    # N and 2N alternate, five pairs, so that a change of machine load hits both sizes.
    pairs = []
    for _ in range(5):
        t_n = {}
        for n in (4000, 8000):
            t = time.perf_counter()
            solve_batch(g[:n], soil="II", friction="mu_i")
            t_n[n] = time.perf_counter() - t
        pairs.append(t_n[8000] / t_n[4000])
    print(f"scaling (mu_i): t(8000)/t(4000) = {statistics.median(pairs):.2f} (median of 5 "
          f"alternating pairs; range {min(pairs):.2f}-{max(pairs):.2f})")
    if args.memory:
        print(f"peak memory, 1e6 samples: {peak_memory(1_000_000):.0f} MiB")
    print(f"this process's peak memory: "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
