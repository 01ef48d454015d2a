"""Golden tests: committed results regenerate from their study files.

The cheap studies run here (seconds each); every committed study is checked bit
for bit by ``scripts/check_regeneration.py`` (minutes, on the machine that made
them). A change of the numbers must come with regenerated results, so these
fail on any unintended change of the model, the estimators or the dataset
layout. Here, on whatever machine runs the tests, metadata, coordinates and
integer data must be identical and floating-point data agree within
``CROSS_MACHINE_TOL`` (derived from the solver's error in
``auger_uq.testing``): numpy's math, BLAS and the numba kernels take other code
paths on another CPU, so another machine's last bits differ (on the machine
that made the results they do not: the script checks identity).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import xarray as xr

from auger_uq.testing import CROSS_MACHINE_TOL, assert_regenerates, assert_same_datasets

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["paper_transients", "paper_zeta_gamma", "user_scene", "quick"])
def test_committed_result_regenerates_identically(name: str, tmp_path: Path) -> None:
    assert_regenerates(ROOT / "studies" / f"{name}.toml", ROOT / "results" / f"{name}.nc",
                       tmp_path, rtol=CROSS_MACHINE_TOL)


def test_a_changed_value_is_caught(tmp_path: Path) -> None:
    """The comparison fails on one changed value (it can fail)."""
    committed = ROOT / "results" / "paper_transients.nc"
    with xr.open_dataset(committed) as ds:
        changed = ds.load().copy(deep=True)
    name = next(iter(changed.data_vars))
    original = float(changed[name].values.flat[0])
    changed[name].values.flat[0] = original + 3 * CROSS_MACHINE_TOL * max(
        1.0, float(abs(changed[name]).max()))
    changed.to_netcdf(tmp_path / "changed.nc")
    with pytest.raises(AssertionError):
        assert_same_datasets(tmp_path / "changed.nc", committed, rtol=CROSS_MACHINE_TOL)
    changed[name].values.flat[0] = original * (1.0 + 1e-13)
    changed.to_netcdf(tmp_path / "tiny.nc")
    with pytest.raises(AssertionError):
        assert_same_datasets(tmp_path / "tiny.nc", committed)  # exact: any bit
    assert_same_datasets(tmp_path / "tiny.nc", committed, rtol=CROSS_MACHINE_TOL)


def test_another_machines_versions_are_not_compared(tmp_path: Path) -> None:
    """Across machines the installed versions may differ; any other attribute may not."""
    committed = ROOT / "results" / "paper_transients.nc"
    with xr.open_dataset(committed) as ds:
        other = ds.load().copy(deep=True)
    other.attrs["numpy_version"] = "0.0.0"
    other.to_netcdf(tmp_path / "versions.nc")
    assert_same_datasets(tmp_path / "versions.nc", committed, rtol=CROSS_MACHINE_TOL)
    with pytest.raises(AssertionError):
        assert_same_datasets(tmp_path / "versions.nc", committed)
    other.attrs["seed"] = 12345
    other.to_netcdf(tmp_path / "seed.nc")
    with pytest.raises(AssertionError):
        assert_same_datasets(tmp_path / "seed.nc", committed, rtol=CROSS_MACHINE_TOL)
