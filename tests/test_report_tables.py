"""Every table cell of every committed report is the dataset's value at the labels it is
printed under (issue 20).

The reports are parsed here, independently of how they are written: a table is found by
its header, each row's label (a gamma, a case "Soil-I g=1.62 tol=0.01", a speed) and each
column's label (a parameter, "gamma 16", a quantile) are read from the text, and the cell
must equal ``ds[var].sel(those labels)`` to the digits printed. A flagged index must be
printed as flagged, never as a number. The check is shown to fail on a table whose columns
are printed in the wrong order (the defect of the steady_breakdown report of session 6).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq.outputs.files import soil_part

RESULTS = Path(__file__).resolve().parents[1] / "results"
NUMBER = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"


def tables(text: str) -> list[tuple[str, list[str], list[list[str]]]]:
    """(heading above, header cells, rows of cells) of every markdown table in ``text``."""
    out, heading, lines = [], "", text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            heading = line.lstrip("# ").strip()
        if line.startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            header = [c.strip() for c in line.strip("|").split("|")]
            rows, i = [], i + 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            out.append((heading, header, rows))
            continue
        i += 1
    return out


def close_to_printed(text: str, value: float) -> bool:
    """``text`` is ``value`` rounded to the digits it shows."""
    m = re.fullmatch(NUMBER, text)
    assert m, f"not a number: {text!r}"
    if "e" in text.lower():
        mant = text.lower().split("e")[0]
        digits = len(mant.split(".")[1]) if "." in mant else 0
        tol = 0.5 * 10.0 ** (int(text.lower().split("e")[1]) - digits)
    else:
        digits = len(text.split(".")[1]) if "." in text else 0
        tol = 0.5 * 10.0 ** (-digits)
    return abs(float(text) - value) <= tol * (1 + 1e-9) + 1e-12


def check_index_cell(cell: str, value: float, half: float, flagged: bool, where: str) -> None:
    if flagged:
        assert not re.fullmatch(rf"{NUMBER} ± {NUMBER}", cell), f"{where}: flagged, printed {cell}"
        assert cell.startswith(("unreliable", "~0", "n/a")), f"{where}: {cell}"
        return
    m = re.fullmatch(rf"({NUMBER}) ± ({NUMBER})", cell)
    assert m, f"{where}: {cell!r}"
    assert close_to_printed(m.group(1), value), f"{where}: {cell} against {value}"
    assert close_to_printed(m.group(2), half), f"{where}: {cell} against ± {half}"


def gamma_of(ds: xr.Dataset, text: str) -> float:
    """The grid gamma printed as ``text`` (``.3g``), unique."""
    hits = [float(g) for g in ds.gamma.values if f"{g:.3g}" == text]
    assert len(hits) == 1, f"gamma {text!r}: {hits}"
    return hits[0]


def check_uq_tables(ds: xr.Dataset, found: list) -> int:
    """Check the index and band tables of one soil's section; returns the cells checked."""
    direct = ds.sel(uq_method="sobol")
    params = [str(p) for p in ds.parameter.values]
    n = 0
    for heading, header, rows in found:
        for row in rows:
            if heading.startswith(("What drives zeta", "Full first-order", "A measurement")):
                g = gamma_of(ds, row[0])
                noise = heading.startswith("A measurement")
                for col, cell in zip(header[1:], row[1:], strict=True):
                    if col in ("ranking", "1 - sum S1"):
                        continue
                    if col == "Shapley of the noise":
                        index, p = "shapley", "noise"
                    elif col.split(" ")[0] in ("S1", "ST"):
                        index, p = col.split(" ")
                    else:
                        index, p = "shapley", col
                    assert p in params, col
                    at = direct.sel(with_noise=noise, gamma=g, parameter=p)
                    check_index_cell(cell, float(at[index]), float(at[f"{index}_conf"]),
                                     bool(at[f"{index}_unreliable"]), f"{heading} {row[0]} {col}")
                    n += 1
            elif heading.startswith("Bands on zeta"):
                g = gamma_of(ds, row[0])
                for col, cell in zip(header[1:], row[1:], strict=True):
                    if col == "mean":
                        value = direct.zeta_mean.sel(with_noise=False, gamma=g)
                    else:
                        who, q = col.split(" ")[:2]
                        value = direct.zeta_quantile.sel(with_noise=who == "measurement",
                                                         gamma=g, quantile=float(q) / 100)
                    assert close_to_printed(cell, float(value)), f"bands {row[0]} {col}: {cell}"
                    n += 1
    return n


def sections_by_soil(text: str, soils: list[str]) -> dict[str, str]:
    """The part of a multi-soil report under each ``## Soil-X`` heading."""
    parts = re.split(r"^## (Soil-\S+)\s*$", text, flags=re.M)
    found = dict(zip(parts[1::2], parts[2::2], strict=True))
    return {s: found[f"Soil-{s}"] for s in soils}


UQ_STUDIES = sorted(p.stem for p in RESULTS.glob("*.nc")
                    if (RESULTS / p.stem / "indices.csv").exists())


def test_the_uq_studies_are_found():
    assert {"quick", "sobol_soil_I", "sobol_soil_II", "user_scene", "pce_bands"} <= set(
        UQ_STUDIES)


@pytest.mark.parametrize("name", UQ_STUDIES)
def test_every_uq_table_cell_is_the_dataset_at_its_labels(name):
    ds = xr.load_dataset(RESULTS / f"{name}.nc")
    text = (RESULTS / name / "report.md").read_text()
    per_gamma = (4 + 2 * 4 + (1 if True in ds.with_noise.values else 0)
                 + 1 + 3 * ds.sizes["with_noise"])  # Shapley, S1 and ST, noise, bands
    if "soil" in ds.dims:
        soils = [str(s) for s in ds.soil.values]
        n = sum(check_uq_tables(soil_part(ds, s), tables(part))
                for s, part in sections_by_soil(text, soils).items())
        n_expected = len(soils) * ds.sizes["gamma"] * per_gamma
    else:
        n = check_uq_tables(ds, tables(text))
        n_expected = ds.sizes["gamma"] * per_gamma
    assert n == n_expected, (n, n_expected)


def breakdown_case(ds: xr.Dataset, text: str) -> dict[str, object]:
    m = re.fullmatch(r"Soil-(\S+) g=(\S+) tol=(\S+)", text)
    assert m, text
    soil = m.group(1)
    g = [float(x) for x in ds.gravity.values if f"{x:g}" == m.group(2)]
    tol = [float(x) for x in ds.tol.values if f"{x:g}" == m.group(3)]
    assert soil in ds.soil.values and len(g) == 1 and len(tol) == 1, text
    return {"soil": soil, "gravity": g[0], "tol": tol[0]}


def check_breakdown(ds: xr.Dataset, text: str) -> int:
    n = 0
    for _, header, rows in tables(text):
        for row in rows:
            at = breakdown_case(ds, row[0])
            for col, cell in zip(header[1:], row[1:], strict=True):
                if col.startswith("gamma "):
                    value = float(ds.depth_to_line.sel(at).sel(depth_gamma=float(col[6:])))
                    if np.isfinite(value):
                        assert close_to_printed(cell, value), f"{row[0]} {col}: {cell} {value}"
                    else:
                        assert cell == "not within H", f"{row[0]} {col}: {cell}"
                elif col in ("median", "q05", "q95"):
                    q = {"median": 0.5, "q05": 0.05, "q95": 0.95}[col]
                    value = float(ds.gamma_break_quantile.sel(at).sel(quantile=q))
                    assert np.isclose(float(cell), value, rtol=5e-4), f"{row[0]} {col}: {cell}"
                elif col == "nominal":
                    value = float(ds.gamma_break_nominal.sel(at))
                    assert np.isclose(float(cell), value, rtol=5e-4), f"{row[0]} {col}: {cell}"
                else:
                    continue
                n += 1
    return n


def test_every_breakdown_cell_is_the_dataset_at_its_labels():
    ds = xr.load_dataset(RESULTS / "steady_breakdown.nc")
    n = check_breakdown(ds, (RESULTS / "steady_breakdown" / "report.md").read_text())
    cases = ds.sizes["soil"] * ds.sizes["gravity"] * ds.sizes["tol"]
    assert n == cases * (4 + ds.sizes["depth_gamma"])


def test_the_check_fails_on_columns_in_the_wrong_order():
    """Session 6's defect: values of gamma 16, 2, 4, 8 under the headers 2, 4, 8, 16."""
    ds = xr.load_dataset(RESULTS / "steady_breakdown.nc")
    at = {"soil": "I", "gravity": 1.62, "tol": 0.01}
    values = [float(ds.depth_to_line.sel(at).sel(depth_gamma=g)) for g in (16.0, 2.0, 4.0, 8.0)]
    wrong = ("| case | gamma 2 | gamma 4 | gamma 8 | gamma 16 |\n|---|---|---|---|---|\n"
             "| Soil-I g=1.62 tol=0.01 | " + " | ".join(f"{v:.3g}" for v in values) + " |\n")
    with pytest.raises(AssertionError):
        check_breakdown(ds, wrong)
    right = wrong.split("\n")[:2] + ["| Soil-I g=1.62 tol=0.01 | " + " | ".join(
        f"{v:.3g}" for v in values[1:] + values[:1]) + " |"]
    assert check_breakdown(ds, "\n".join(right)) == 4


def test_a_flagged_index_printed_as_a_number_fails():
    ds = xr.load_dataset(RESULTS / "quick.nc")
    direct = ds.sel(uq_method="sobol", with_noise=False)
    g = float(ds.gamma[0])
    at = direct.sel(gamma=g, parameter="mu_0")
    text = f"{float(at.shapley):.3f} ± {float(at.shapley_conf):.3f}"
    check_index_cell(text, float(at.shapley), float(at.shapley_conf), False, "ok")
    with pytest.raises(AssertionError):
        check_index_cell(text, float(at.shapley), float(at.shapley_conf), True, "flagged")


def test_reported_zeta_bands_are_never_below_zero():
    """zeta is a mass fraction: no committed band, model only or with the surrogate, is < 0."""
    for path in sorted(RESULTS.glob("*.nc")):
        with xr.open_dataset(path) as ds:
            if "zeta_quantile" not in ds:
                continue
            q = ds.zeta_quantile  # every band: model only, a measurement, a plan's
            assert float(q.min()) >= 0.0, (path.name, float(q.min()))


@pytest.mark.parametrize("name", sorted(p.parent.name for p in RESULTS.glob("*/report.md")))
def test_every_committed_figure_is_in_its_report(name):
    """No figure in results/NAME/ that its report does not name (a stale file of an
    earlier run), and none named that is not there."""
    text = (RESULTS / name / "report.md").read_text()
    pngs = {p.name for p in (RESULTS / name).glob("*.png")}
    named = set(re.findall(r"`([\w.-]+\.png)`", text))
    assert pngs == named, (sorted(pngs - named), sorted(named - pngs))


@pytest.mark.parametrize("name", UQ_STUDIES)
def test_the_csv_exports_are_the_dataset(name):
    """indices.csv and bands.csv: one row per value, each the dataset's at its labels."""
    import csv

    ds = xr.load_dataset(RESULTS / f"{name}.nc")
    parts = ({str(s): soil_part(ds, str(s)) for s in ds.soil.values} if "soil" in ds.dims
             else {None: ds})
    lines = (RESULTS / name / "indices.csv").read_text().splitlines()
    assert lines[0].startswith("# ") and "[-]" in lines[0]
    rows = list(csv.DictReader(lines[1:]))
    n_noise = sum(1 for _ in ds.with_noise.values)
    n_expected = len(parts) * ds.sizes["gamma"] * 3 * (
        (ds.sizes["parameter"] - 1) + (ds.sizes["parameter"] if n_noise == 2 else 0))
    assert len(rows) == n_expected
    for row in rows:
        part = parts[row["soil"]] if None not in parts else ds
        at = part.sel(uq_method="sobol", with_noise=row["output"] == "zeta_obs",
                      gamma=float(row["gamma"]), parameter=row["parameter"])
        i = row["index"]
        assert float(row["estimate"]) == float(at[i]) or np.isnan(float(at[i]))
        assert float(row["half_width"]) == float(at[f"{i}_conf"]) or np.isnan(
            float(at[f"{i}_conf"]))
        assert row["reliable"] == ("false" if bool(at[f"{i}_unreliable"]) else "true")
    bands = list(csv.DictReader((RESULTS / name / "bands.csv").read_text().splitlines()[1:]))
    assert len(bands) == len(parts) * ds.sizes["gamma"] * n_noise
    for row in bands:
        part = parts[row["soil"]] if None not in parts else ds
        at = part.sel(uq_method="sobol", with_noise=row["output"] == "zeta_obs",
                      gamma=float(row["gamma"]))
        assert float(row["q50"]) == float(at.zeta_quantile.sel(quantile=0.5))
        assert float(row["mean"]) == float(at.zeta_mean)


def test_every_sweep_and_transients_cell_is_the_dataset_at_its_labels():
    ds = xr.load_dataset(RESULTS / "paper_zeta_gamma.nc")
    (_, header, rows), = [t for t in tables((RESULTS / "paper_zeta_gamma" / "report.md")
                                           .read_text()) if t[1][0] == "soil"]
    rpm = float(header[2].split(", ")[1].split(" ")[0])
    for soil, g, zeta, steady in rows:
        z = float(ds.zeta.sel(friction="mu_i", soil=soil, rpm=rpm).interp(gamma=float(g)))
        zs = float(ds.zeta_steady.sel(soil=soil).interp(gamma=float(g)))
        assert close_to_printed(zeta, z) and close_to_printed(steady, zs), (soil, g)
    assert len(rows) == ds.sizes["soil"] * 7
    ds = xr.load_dataset(RESULTS / "paper_transients.nc")
    (_, header, rows), = tables((RESULTS / "paper_transients" / "report.md").read_text())
    assert header[:3] == ["v [mm/min]", "gamma", "zeta(H)"]
    for row in rows:
        at = ds.sel(speed=float(row[0]))
        assert close_to_printed(row[2], float(at.zeta_end)), row
        assert close_to_printed(row[3], float(at.u_i_over_v.isel(depth=-1))), row
        assert close_to_printed(row[-1], float(at.torque.isel(depth=-1))), row
    assert len(rows) == ds.sizes["speed"]


def test_the_results_readme_states_each_uq_datasets_findings():
    """results/README.md's lines of a uq study are its dataset's findings and quantiles."""
    from auger_uq.outputs import uq_report

    text = (RESULTS / "README.md").read_text()
    for name in UQ_STUDIES:
        section = text.split(f"## {name} (uq")[1].split("\n## ")[0]
        ds = xr.load_dataset(RESULTS / f"{name}.nc")
        parts = ([soil_part(ds, str(s)) for s in ds.soil.values] if "soil" in ds.dims
                 else [ds])
        for part in parts:
            assert uq_report.findings(part)[0] in section, name
            q = part.zeta_quantile.sel(uq_method="sobol", with_noise=False)
            for g in (float(part.gamma[0]), float(part.gamma[-1])):
                at = q.sel(gamma=g)
                cell = " / ".join(f"{float(at.sel(quantile=lv)):.3f}" for lv in (0.05, 0.5, 0.95))
                assert f"gamma {g:.3g}: {cell}" in section, (name, g, cell)
