"""Run a study file end to end: datasets, figures, report.

``run_study(config, out_dir)`` writes ``out_dir/NAME.nc``, the figures
``out_dir/NAME/*.png``, ``out_dir/NAME/report.md`` and
``out_dir/NAME/summary.json`` (the numbers ``results/README.md`` is built
from). Every file is written atomically, so a killed run never leaves a
truncated result and never replaces a good one with a broken one.
"""

from __future__ import annotations

import builtins
import json
import os
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import __version__
from .batch import BatchOptions
from .config import StudyConfig
from .ensemble import ZetaModel
from .params import InputError
from .priors import study_inputs
from .status import STATUS_MEANINGS


def _progress_map(inner: Callable[..., Iterable], desc: str, enabled: bool | None):
    """Wrap a map-like callable with a tqdm bar over chunks (quiet when not a terminal)."""

    def mapped(func, chunks):
        from tqdm.auto import tqdm

        chunks = list(chunks)
        disable = (not enabled) if enabled is not None else None
        bar = tqdm(total=len(chunks), desc=desc, unit="chunk", disable=disable, leave=False)
        try:
            for result in inner(func, chunks):
                bar.update(1)
                yield result
        finally:
            bar.close()

    return mapped


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def save_netcdf(ds: xr.Dataset, path: Path) -> Path:
    """Atomic netCDF write (the UQ engine's :func:`auger_uq.uq.save_dataset`)."""
    from .uq import save_dataset

    return save_dataset(ds, path)


def provenance_attrs(config: StudyConfig, settings: dict[str, Any]) -> dict[str, Any]:
    """CF global attributes with the study file, its hash, seed and versions."""
    from importlib.metadata import version

    attrs: dict[str, Any] = {
        "Conventions": "CF-1.10",
        "title": config.title,
        "source": f"auger_uq {__version__}; settings: {json.dumps(settings, sort_keys=True)}",
        "history": f"created by auger_uq {__version__} from {Path(config.path).name}",
        "study_text": config.text,
        "study_sha256": config.sha256,
        "seed": int(config.seed),
        "auger_uq_version": __version__,
    }
    for package in ("numpy", "scipy", "SALib", "chaospy", "xarray", "netCDF4"):
        attrs[f"{package.lower()}_version"] = version(package)
    return attrs


def make_map(config: StudyConfig, workers: int | None = None, scheduler: str | None = None):
    """The map-like callable of the run: in-process, local processes, or a Dask cluster.

    Returns
    -------
    map, closer
        ``closer()`` shuts the pool or client down.
    """
    workers = config.workers if workers is None else workers
    scheduler = config.scheduler if scheduler is None else scheduler
    if scheduler:
        from distributed import Client

        client = Client(scheduler)

        def dask_map(func, chunks):
            futures = client.map(func, list(chunks), pure=False)
            for fut in futures:
                yield fut.result()

        return dask_map, client.close
    if workers and workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=workers)
        return pool.map, pool.shutdown
    return builtins.map, (lambda: None)


def run_study(
    config: StudyConfig,
    out_dir: str | Path = "results",
    *,
    progress: bool | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Run one study and write its outputs.

    Parameters
    ----------
    config : StudyConfig
        A validated study (:func:`auger_uq.config.load_study`).
    out_dir : path
        Output directory (created); results go to ``out_dir/NAME.nc`` and
        ``out_dir/NAME/``.
    progress : bool or None
        Progress bar: None shows it only on a terminal.
    workers, scheduler : optional
        Override the study's ``[run]`` backend.

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    out_dir = Path(out_dir)
    try:
        (out_dir / config.name).mkdir(parents=True, exist_ok=True)
        probe = out_dir / config.name / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise InputError(f"--out: cannot write to {out_dir}: {err.strerror}") from None
    from . import studies

    t0 = time.perf_counter()
    mapper, close = make_map(config, workers, scheduler)
    try:
        summary = studies.KINDS[config.kind](config, out_dir, _progress_map(
            mapper, config.name, progress))
    finally:
        close()
    summary["run_seconds"] = round(time.perf_counter() - t0, 1)
    summary["study"] = config.name
    summary["kind"] = config.kind
    write_text_atomic(out_dir / config.name / "summary.json",
                      json.dumps(summary, indent=1, sort_keys=True, default=_json_default))
    from .report import write_results_readme

    write_results_readme(out_dir)
    return summary


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def zeta_model(config: StudyConfig, *, soil: str | None = None, gravity: float | None = None,
               output: str = "zeta", gamma: tuple[float, ...] | None = None) -> ZetaModel:
    """The :class:`ZetaModel` of a study's [model] table and inputs."""
    m = config.model
    return ZetaModel(parameters=tuple(config.inputs), gamma=tuple(gamma or config.gamma),
                     soil=soil or m.soil, rpm=m.rpm, friction=m.friction,
                     gravity=m.gravity if gravity is None else gravity, depth=m.depth,
                     options=BatchOptions(), output=output)


def inputs_of(config: StudyConfig, soil: str | None = None):
    """The study's uncertain inputs (defaults of the soil, overridden by [priors])."""
    return study_inputs(soil or config.model.soil, config.inputs, config.priors)


def status_counts(status: np.ndarray) -> dict[str, int]:
    """Count of each status name in an array of codes."""
    codes, counts = np.unique(np.asarray(status), return_counts=True)
    return {STATUS_MEANINGS.get(int(c), str(c)): int(n) for c, n in zip(codes, counts,
                                                                         strict=True)}
