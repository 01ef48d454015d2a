"""Public test helpers (as ``xarray.testing`` and ``SALib.test_functions``).

* Reference functions with closed-form sensitivity indices: the Ishigami
  function (evaluated by SALib) over its uniform box, with its exact first-order,
  total and Shapley indices.
* The tiny study text the tests run end to end (Soil-I, constant friction,
  two gammas, seconds in-process).
* :func:`assert_regenerates`: a study file, run again, gives back the committed
  dataset (every group of its netCDF file) exactly.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr
from numpy.typing import NDArray
from SALib.test_functions import Ishigami

from auger_uq.scenario.priors import study_inputs
from auger_uq.scenario.zeta_model import DomainPredicate, SteadySlopeCoordinates, ZetaModel
from auger_uq.uq import IndexSettings, PCESettings, SurrogateOptions, run_uq
from auger_uq.uq.distributions import UncertainInput, Uniform

ISHIGAMI_A, ISHIGAMI_B = 7.0, 0.1
"""The usual constants of the Ishigami function (Ishigami & Homma 1990)."""


def ishigami(x: NDArray[np.float64], a: float = ISHIGAMI_A,
             b: float = ISHIGAMI_B) -> NDArray[np.float64]:
    """sin x1 + a sin^2 x2 + b x3^4 sin x1 (SALib's implementation), shape (n,)."""
    return Ishigami.evaluate(np.asarray(x, dtype=float), A=a, B=b)


def ishigami_inputs() -> list[UncertainInput]:
    """x1, x2, x3 independent uniform on [-pi, pi] [-]."""
    return [UncertainInput(f"x{i}", "1", 0.0, Uniform(-math.pi, math.pi)) for i in (1, 2, 3)]


def ishigami_indices(a: float = ISHIGAMI_A, b: float = ISHIGAMI_B) -> dict[str, NDArray | float]:
    """Exact indices and moments of :func:`ishigami` over :func:`ishigami_inputs`.

    Partial variances (Sobol' & Levitan 1999): V1 = (1 + b pi^4 / 5)^2 / 2,
    V2 = a^2 / 8, V13 = b^2 pi^8 (1/18 - 1/50); the Shapley effects split V13
    equally between x1 and x3 (Owen 2014: an interaction is shared by its inputs).

    Returns
    -------
    dict
        ``S1``, ``ST``, ``shapley`` (arrays over x1, x2, x3), ``S13``, ``mean``
        (a / 2) and ``var``.
    """
    v1 = 0.5 * (1.0 + b * math.pi**4 / 5.0) ** 2
    v2 = a**2 / 8.0
    v13 = b**2 * math.pi**8 * (1.0 / 18.0 - 1.0 / 50.0)
    var = v1 + v2 + v13
    return {"S1": np.array([v1, v2, 0.0]) / var, "ST": np.array([v1 + v13, v2, v13]) / var,
            "shapley": np.array([v1 + v13 / 2, v2, v13 / 2]) / var, "S13": v13 / var,
            "mean": a / 2.0, "var": var}


def tiny_study_text(name: str = "tiny", seed: int = 3,
                    gammas: Sequence[float] = (2.0, 8.0)) -> str:
    """The smallest ``uq`` study the tests run end to end (Soil-I, constant friction).

    16 base samples x 10 replicates, PCE up to degree 2: a few seconds in-process.
    """
    values = ", ".join(f"{float(g)!r}" for g in gammas)
    return (f'[study]\nname = "{name}"\nkind = "uq"\nseed = {int(seed)}\n'
            '[model]\nsoil = "I"\nfriction = "constant"\n'
            f"[gamma]\nvalues = [{values}]\n"
            "[sobol]\nn_base = 16\nreplicates = 10\n"
            "[pce]\nmax_degree = 2\n")


def netcdf_groups(path: str | Path) -> list[str | None]:
    """The root (None) and every group path of a netCDF file, depth first."""
    groups: list[str | None] = [None]
    with netCDF4.Dataset(path) as nc:
        stack = [nc]
        while stack:
            node = stack.pop()
            for child in node.groups.values():
                groups.append(child.path)
                stack.append(child)
    return groups


def wall_clock_variables(ds: xr.Dataset) -> list[str]:
    """Variables that measure this machine, not the model: wall times, what is computed
    from them, and results a wall-clock budget can change. Recognised by "wall" in
    their long name."""
    return [str(name) for name, var in ds.variables.items()
            if "wall" in str(var.attrs.get("long_name", "")).lower()]


ZETA_SOLVER_ERROR = 5e-7
"""Largest error in zeta [-] of the batch solver against the reference solver at rtol 1e-10
(``benchmarks/bench_solver.py``, 1000 samples of the study box)."""

CROSS_MACHINE_TOL = 2e-5
"""How far [-, relative to a variable's largest magnitude, at least 1] a result made on
another CPU may lie from a committed one.

The same CPU and package versions give the same bits. Another CPU (other SIMD code paths in
numpy's math, another instruction set for the numba kernels and BLAS) changes last bits, and
an adaptive step that lands one ulp differently changes a solve by up to its error: two
machines' values of zeta each lie within :data:`ZETA_SOLVER_ERROR` of the model's, so they
differ by at most 1e-6. An index is a ratio of variance estimates; a change delta of every
zeta moves it by at most about 2 delta / sigma_zeta, and sigma_zeta >= 0.1 in the committed
studies: 2e-5. Measured between an AVX-512 machine and an AVX2 one (quick, user_scene,
paper_transients): 1.2e-7 at most."""


def _assert_same(a: xr.Dataset, b: xr.Dataset, rtol: float) -> None:
    timed = wall_clock_variables(b)
    a, b = a.drop_vars(timed, errors="ignore"), b.drop_vars(timed, errors="ignore")
    for ds in (a, b):  # durations measured on this machine, stored as attributes
        for key in [k for k in ds.attrs if "seconds" in k or (rtol and k.endswith("_version"))]:
            del ds.attrs[key]  # and, across machines, the versions installed there
    if rtol == 0.0:
        xr.testing.assert_identical(a, b)
        return
    # everything identical but the floating-point data, which is close
    floats = [v for v in b.variables if b[v].dtype.kind in "fc"]
    xr.testing.assert_identical(a.drop_vars(floats, errors="ignore"),
                                b.drop_vars(floats, errors="ignore"))
    for v in floats:
        if v not in a.variables:
            raise AssertionError(f"variable {v} missing")
        if a[v].attrs != b[v].attrs or a[v].dims != b[v].dims:
            raise AssertionError(f"variable {v}: attributes or dimensions differ")
        finite = np.abs(b[v].values[np.isfinite(b[v].values)])
        scale = max(1.0, float(finite.max())) if finite.size else 1.0
        np.testing.assert_allclose(a[v].values, b[v].values, rtol=0.0, atol=rtol * scale,
                                   equal_nan=True, err_msg=f"variable {v}")


def assert_same_datasets(new: str | Path, committed: str | Path, *, rtol: float = 0.0) -> None:
    """Every group of two netCDF files holds identical datasets.

    Parameters
    ----------
    new, committed : path
    rtol : float
        0 (default): ``xarray.testing.assert_identical``, bit for bit (wall-clock
        measurements are left out: :func:`wall_clock_variables` and attributes
        named ``*seconds*``). Above 0 (:data:`CROSS_MACHINE_TOL` for results made on
        another machine): everything is identical except the ``*_version``
        attributes, which are not compared, and floating-point data, which must agree
        within ``rtol`` times each variable's largest magnitude (at least 1).
    """
    new_groups, old_groups = netcdf_groups(new), netcdf_groups(committed)
    if sorted(map(str, new_groups)) != sorted(map(str, old_groups)):
        raise AssertionError(f"{new}: groups {new_groups} differ from {old_groups}")
    for group in old_groups:
        with xr.open_dataset(new, group=group) as a, xr.open_dataset(committed,
                                                                    group=group) as b:
            try:
                _assert_same(a.load(), b.load(), rtol)
            except AssertionError as err:
                raise AssertionError(f"{Path(new).name}, group {group or '/'}: {err}") from None


def assert_regenerates(study: str | Path, committed: str | Path, out_dir: str | Path, *,
                       rtol: float = 0.0) -> Path:
    """Run ``study`` into ``out_dir`` and check its NAME.nc against ``committed``.

    ``rtol`` as in :func:`assert_same_datasets`.

    Returns
    -------
    pathlib.Path
        The regenerated dataset.
    """
    from auger_uq.run.pipeline import run_study
    from auger_uq.spec.study_file import load_study

    config = load_study(study)
    run_study(config, out_dir, progress=False)
    new = Path(out_dir) / f"{config.name}.nc"
    assert_same_datasets(new, committed, rtol=rtol)
    return new


COVERAGE_GAMMA = 16.5
"""The speed ratio of the model coverage case (Soil-II, mu(I), default priors truncated to
the domain, no noise): issue 24's reference point."""

COVERAGE_REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "data" / (
    "soil_II_gamma16_5_reference.json")
"""Its high-accuracy indices (``benchmarks/coverage_model.py --reference`` writes them)."""


def coverage_run(seed: int, indices: IndexSettings, pce: PCESettings,
                 gamma: float = COVERAGE_GAMMA, coordinates: str = "inputs") -> xr.Dataset:
    """One run of :func:`auger_uq.uq.run_uq` on the model coverage case (see
    :data:`COVERAGE_GAMMA`), as a study of it would run it (zeta floored at 0);
    ``coordinates``: the surrogate's, as ``[pce] coordinates``."""
    names = ("mu_s", "mu_0", "eta", "I_0")
    model = ZetaModel(parameters=names, gamma=(float(gamma),), soil="II")
    domain = DomainPredicate(names, "II")
    return run_uq(model, study_inputs("II", names), [float(gamma)], seed=seed, noise=None,
                  domain=domain, indices=indices, pce=pce, chunk_size=4096,
                  surrogate=SurrogateOptions(floor=0.0, coordinates=(
                      SteadySlopeCoordinates(domain) if coordinates == "steady_slope"
                      else None)))


def coverage_hits(ds: xr.Dataset, reference: dict[str, list[float]]) -> dict[str, NDArray]:
    """Per index (S1, ST, shapley) and input: does the direct estimator's interval of one
    run (:func:`coverage_run`) cover the reference? The reference's own half-width widens
    the interval (``hypot``), so a reference a little off is not counted against it."""
    direct = ds.sel(uq_method="sobol", with_noise=False).isel(gamma=0)
    return {k: np.abs(direct[k].values - np.asarray(reference[k])) <= np.hypot(
        direct[f"{k}_conf"].values, np.asarray(reference[f"{k}_conf"]))
        for k in ("S1", "ST", "shapley")}


COVERAGE_SMALL = (IndexSettings(n_base=16, replicates=40, surrogate_n_base=256),
                  PCESettings(degrees=tuple(range(1, 7)), n_samples=256))
"""The small size of the model coverage case: 40 replicates of 16 base samples (640 blocks,
the smallest design a committed study starts with), a PCE on 256 points, nothing grown."""


def coverage_hits_of(seed: int, indices: IndexSettings = COVERAGE_SMALL[0],
                     pce: PCESettings = COVERAGE_SMALL[1],
                     coordinates: str = "inputs") -> dict[str, NDArray]:
    """:func:`coverage_hits` of the run of ``seed`` against :data:`COVERAGE_REFERENCE`
    (picklable, for a process pool)."""
    return coverage_hits(coverage_run(seed, indices, pce, coordinates=coordinates),
                         json.loads(COVERAGE_REFERENCE.read_text()))
