"""Datasets on disk: one netCDF file, or a root and one group per dataset (atomic), and
the per-soil layout of a multi-soil uq dataset."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq._base.atomic import atomic_write
from auger_uq.uq import save_dataset


def summary_json(summary: dict[str, Any]) -> str:
    """The text of ``summary.json``: sorted keys, numpy scalars and arrays as plain JSON.

    Strict JSON (RFC 8259): a NaN or infinite number is written as ``null`` (a value not
    computed), never as the bare ``NaN`` tokens strict parsers reject. Reports are made
    from ``json.loads(summary_json(summary))``, the summary as a reader of the file sees
    it (:mod:`auger_uq.outputs.rebuild`), so they see ``None`` there too.
    """
    return json.dumps(_strict(summary), indent=1, sort_keys=True, default=_json_default,
                      allow_nan=False)


def _strict(obj: Any) -> Any:
    """``obj`` with every non-finite float (numpy's too, and in arrays) replaced by None."""
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _strict(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def as_read_back(summary: dict[str, Any]) -> dict[str, Any]:
    """``summary`` as ``summary.json`` gives it back (key order, lists, plain numbers)."""
    return json.loads(summary_json(summary))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def save_netcdf(ds: xr.Dataset, path: Path) -> Path:
    """Atomic netCDF write (the UQ engine's :func:`auger_uq.uq.save_dataset`)."""
    return save_dataset(ds, path)


def save_groups(root: xr.Dataset, groups: dict[str, xr.Dataset], path: Path) -> Path:
    """Atomic netCDF-4 write of ``root`` and one group per dataset of ``groups``.

    Numeric variables are zlib-compressed (lossless), as by :func:`save_netcdf`;
    :func:`load_groups` reads the file back.
    """
    def write(tmp: str) -> None:
        root.to_netcdf(tmp, mode="w", engine="netcdf4", format="NETCDF4")
        for name, ds in groups.items():
            encoding = {v: {"zlib": True, "complevel": 4} for v, var in ds.variables.items()
                        if var.dtype.kind in "fiub"}
            ds.to_netcdf(tmp, mode="a", group=name, engine="netcdf4", format="NETCDF4",
                         encoding=encoding)

    return atomic_write(path, write)


def load_groups(path: str | Path) -> tuple[xr.Dataset, dict[str, xr.Dataset]]:
    """The root dataset and every group of a file written by :func:`save_groups` (in memory)."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        names = list(nc.groups)
    return (xr.load_dataset(path, engine="netcdf4"),
            {name: xr.load_dataset(path, group=name, engine="netcdf4") for name in names})


def concat_soils(parts: list[xr.Dataset], soils: tuple[str, ...]) -> xr.Dataset:
    """One dataset of the per-soil datasets of a uq study, along a ``soil`` dimension.

    Attributes the parts share are kept; one that differs (the seed, the scene, the
    target) is kept per soil as ``NAME_soil_SOIL``, so that :func:`soil_part` gives
    back each part's attributes and nothing of the provenance is lost.
    """
    ds = xr.concat(parts, dim=xr.DataArray(list(soils), dims="soil", name="soil",
                                           attrs={"long_name": "soil preset"}),
                   combine_attrs="drop", data_vars="all")
    first = parts[0].attrs
    common = {k: v for k, v in first.items()
              if all(k in p.attrs and _same(p.attrs[k], v) for p in parts[1:])}
    ds.attrs = {**common, **{f"{k}_soil_{soil}": v for soil, p in zip(soils, parts, strict=True)
                             for k, v in p.attrs.items() if k not in common}}
    return ds


def _same(a: Any, b: Any) -> bool:
    return bool(np.array_equal(a, b)) if isinstance(a, np.ndarray | list) else a == b


def soil_part(ds: xr.Dataset, soil: str) -> xr.Dataset:
    """The dataset of one soil of :func:`concat_soils`' result, with that soil's attributes."""
    part = ds.sel(soil=soil)
    tail = f"_soil_{soil}"
    own = {k.removesuffix(tail): v for k, v in ds.attrs.items() if k.endswith(tail)}
    part.attrs = {**{k: v for k, v in ds.attrs.items() if "_soil_" not in k}, **own}
    return part
