"""A report states only what its dataset holds (issue 20 items 2 and 4, issue 22 item 2).

A small study is run once; its dataset is then changed the way a hostile setting or a failed
run would change it (every index NaN, another noise level, everything flagged, an excluded
mass of zero or not), and the report made from the changed dataset must follow: no ranking
of values that are not there, the noise level of the dataset, no sentence that does not
apply, a findings paragraph first and a priors table.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq.outputs import uq_report
from auger_uq.run.pipeline import run_study
from auger_uq.spec.study_file import load_study
from auger_uq.testing import tiny_study_text


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple[xr.Dataset, dict]:
    root = tmp_path_factory.mktemp("tiny")
    (root / "tiny.toml").write_text(tiny_study_text())
    run_study(load_study(root / "tiny.toml"), root / "out", progress=False)
    ds = xr.load_dataset(root / "out" / "tiny.nc")
    return ds, json.loads((root / "out" / "tiny" / "summary.json").read_text())


def test_the_report_answers_first_and_states_its_priors(tiny):
    ds, s = tiny
    text = uq_report.uq_report(ds, s)
    heads = re.findall(r"^## (.+)$", text, re.M)
    assert heads[:2] == ["Findings", "Priors"]
    findings = text.split("## Findings")[1].split("##")[0]
    top = uq_report.ranking(ds, float(ds.gamma[0])).split(" ")[0]
    assert f"{top} at gamma" in findings
    for p in ("mu_s", "mu_0", "eta", "I_0"):
        assert re.search(rf"^\| {p} \[", text, re.M), p
    assert "default: tan of the repose angle ± 1 deg" in text


def test_all_nan_indices_are_not_ranked(tiny):
    ds, s = tiny
    bad = ds.copy(deep=True)
    for k in ("S1", "ST", "shapley"):
        bad[k][:] = np.nan
        bad[f"{k}_unreliable"][:] = True
    text = uq_report.uq_report(bad, s)
    assert "not computed (every Shapley effect is flagged)" in text
    assert not re.search(r"mu_\w+ [>~] ", text), "a ranking of values that are not there"
    assert "no Shapley effect is resolved" in text
    assert "nan" not in text.lower().replace("nan)", "")  # no bare NaN printed


def test_the_noise_level_is_the_datasets(tiny):
    ds, s = tiny
    other = ds.copy(deep=True)
    other.attrs["noise_model"] = json.dumps({"form": "multiplicative", "sigma": 0.3})
    text = uq_report.uq_report(other, s)
    assert "30 % multiplicative measurement noise" in text
    assert "10 %" not in text
    assert "zeta (1 + 0.3 e)" in text


def test_no_domain_sentence_where_nothing_is_excluded(tiny):
    ds, s = tiny
    assert float(ds.excluded_fraction[0]) == 0.0  # Soil-I: nothing outside the domain
    text = uq_report.uq_report(ds, s)
    assert "No draw of the prior box fell outside the model's domain" in text
    assert "conditioned on the domain" not in text.split("## Priors")[0]
    shifted = ds.copy(deep=True)
    shifted["excluded_fraction"][:] = 0.25
    text = uq_report.uq_report(shifted, s)
    assert "25.0 % of the prior box lies outside the model's domain" in text


def test_a_flagged_index_is_named_with_its_reason(tiny):
    ds, s = tiny
    flagged = ds.copy(deep=True)
    at = {"uq_method": "sobol", "with_noise": False, "parameter": "mu_0"}
    flagged["ST"].loc[at] = 1.3
    flagged["ST_conf"].loc[at] = 0.05
    flagged["ST_unreliable"].loc[at] = True
    text = uq_report.uq_report(flagged, s)
    assert "unreliable (above 1 beyond its interval)" in text
    assert "1.30 ±" not in text


def test_the_half_widths_have_two_significant_digits(tiny):
    ds, s = tiny
    text = uq_report.uq_report(ds, s)
    halves = re.findall(r"± (\d+\.\d+)", text)
    assert halves
    for h in halves:
        digits = h.lstrip("0.").rstrip()
        assert len(digits) == 2 or float(h) >= 0.1, h
    assert "± 0.00 " not in text and "± 0.00 |" not in text


def test_a_target_not_met_is_said_at_the_gammas_above_it(tiny):
    ds, s = tiny
    direct = ds.sel(uq_method="sobol")
    largest = {float(g): max(float(direct[f"{i}_conf"].sel(gamma=g).max())
                             for i in ("S1", "ST", "shapley")) for g in ds.gamma.values}
    settings = json.loads(ds.attrs["index_settings"])
    # a target between the smallest and the largest of the gammas' largest half-widths
    target = float(np.mean(sorted(largest.values())[:2]))
    above = [g for g, hw in largest.items() if hw > target]
    assert 0 < len(above) < len(largest)
    changed = ds.copy(deep=True)
    changed.attrs["index_settings"] = json.dumps({**settings, "target_half_width": target})
    text = uq_report.uq_report(changed, uq_report.summarize(changed))
    line = next(ln for ln in text.splitlines() if ln.startswith(f"Target {target:g} not met"))
    named = [float(x) for x in line.split("gamma ")[1].split(":")[0].split(";")[0].split(", ")]
    assert named == pytest.approx(above, rel=5e-3)
    assert uq_report.summarize(changed)["target_unmet_gamma"] == pytest.approx(above)
    met = ds.copy(deep=True)
    met.attrs["index_settings"] = json.dumps({**settings, "target_half_width": 1.0})
    assert "not met" not in uq_report.uq_report(met, uq_report.summarize(met))


def test_the_surrogates_coordinates_are_said_where_they_are_not_the_inputs(tiny):
    """A dataset whose PCE was fitted in the steady-slope coordinates says so in the
    cross-check section; one fitted in the inputs says nothing of coordinates."""
    ds, s = tiny
    assert ds.attrs["pce_coordinates"] == "inputs"
    assert "coordinates" not in uq_report.uq_report(ds, s)
    changed = ds.copy(deep=True)
    changed.attrs["pce_coordinates"] = "steady_slope"
    text = uq_report.uq_report(changed, uq_report.summarize(changed))
    section = text.split("Direct against surrogate")[1].split("\n#")[0]
    assert "mu_0 replaced by the steady line's slope s = (1 - zeta_s)/(gamma - 1)" in section


def _shows_data(ax) -> bool:
    """Some artist of ``ax`` draws something visible: a polygon of non-zero area, a segment
    of non-zero length, a marker or a scatter point at a finite place, a bar."""
    from matplotlib.collections import LineCollection, PathCollection

    for coll in ax.collections:
        if isinstance(coll, PathCollection):  # markers at offsets
            if np.isfinite(np.asarray(coll.get_offsets(), float)).all(axis=-1).any():
                return True
            continue
        for path in coll.get_paths():
            v = path.vertices[np.isfinite(path.vertices).all(axis=1)]
            if len(v) < 2:
                continue
            extent = np.ptp(v, axis=0)
            if (extent.max() > 0) if isinstance(coll, LineCollection) else (extent.min() > 0):
                return True
    for line in ax.lines:
        x, y = (np.asarray(a, float) for a in line.get_data())
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.sum() >= 2 or (ok.any() and line.get_marker() not in (None, "None", "", " ")):
            return True
    return any(p.get_width() > 0 and p.get_height() > 0 for p in ax.patches
               if hasattr(p, "get_width"))


def test_a_blank_panel_is_detected():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2)
    a.stackplot([4.0], np.array([[0.2], [0.8]]))  # one gamma: zero-width polygons
    b.bar([4.0], [0.5], width=1.0)
    assert not _shows_data(a) and _shows_data(b)
    plt.close(fig)


@pytest.mark.parametrize("gammas", [(4.0,), (2.0, 8.0)])
def test_the_figures_of_a_one_and_a_two_gamma_study_show_data(tmp_path, gammas, recwarn,
                                                                monkeypatch):
    """Every data panel of every figure draws something, and matplotlib does not warn, at one
    gamma and at two (issue 20 item 5)."""
    from auger_uq.outputs import plots

    drawn: dict[str, object] = {}
    save = plots._save

    def keep(fig, path):
        drawn[Path(path).name] = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
        return save(fig, path)

    monkeypatch.setattr(plots, "_save", keep)
    (tmp_path / "s.toml").write_text(tiny_study_text(name="s", gammas=gammas))
    run_study(load_study(tmp_path / "s.toml"), tmp_path / "out", progress=False)
    assert not [w for w in recwarn if "matplotlib" in str(w.filename)
                or "xlim" in str(w.message).lower()]
    assert {"shapley_stacked.png", "indices.png", "zeta_bands.png"} <= set(drawn)
    for name, axes in drawn.items():
        for ax in axes:
            assert _shows_data(ax), (name, ax.get_title(), ax.get_ylabel())
