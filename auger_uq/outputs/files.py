"""Writing datasets: one netCDF file, or a root and one group per dataset (atomic)."""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from auger_uq._base.atomic import atomic_write


def save_netcdf(ds: xr.Dataset, path: Path) -> Path:
    """Atomic netCDF write (the UQ engine's :func:`auger_uq.uq.save_dataset`)."""
    from auger_uq.uq import save_dataset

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
