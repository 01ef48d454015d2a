"""Reports: the numbers a reader needs, in markdown, from the datasets.

Each study writes ``NAME/report.md`` and ``NAME/summary.json``;
:func:`write_results_readme` collects every summary under an output directory
into its ``README.md``, so the findings can be read without running anything.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .config import StudyConfig


def _f(x: float, nd: int = 3) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "n/a"
    return f"{x:.{nd}f}"


def _g(x: float) -> str:
    if x is None or not np.isfinite(x):
        return "n/a"
    return f"{x:.3g}"


_BAND_EDGES = ((1.0, 5.0, "gamma < 5"), (5.0, 20.0, "5 <= gamma < 20"),
               (20.0, np.inf, "gamma >= 20"))
"""The low / mid / high gamma bands of the rankings, in gamma order."""


def _bands(gamma: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Split a gamma grid into low / mid / high bands (by value)."""
    return [(name, (gamma >= lo) & (gamma < hi)) for lo, hi, name in _BAND_EDGES
            if np.any((gamma >= lo) & (gamma < hi))]


def summarize_uq(ds: xr.Dataset) -> dict[str, Any]:
    """Ranking per gamma band, noise share, band widths, PCE quality, domain counts."""
    gamma = ds.gamma.values
    out: dict[str, Any] = {"gamma": gamma.tolist()}
    st = ds.ST.sel(uq_method="sobol")
    params = [str(p) for p in ds.parameter.values]
    ranking = {}
    for name, sel in _bands(gamma):
        mean_st = st.sel(with_noise=False).isel(gamma=np.flatnonzero(sel)).mean("gamma")
        model_params = [p for p in params if p != "noise"]
        order = sorted(model_params, key=lambda p: -float(mean_st.sel(parameter=p)))
        ranking[name] = [(p, round(float(mean_st.sel(parameter=p)), 3)) for p in order]
    out["ranking_model_only"] = ranking
    if True in ds.with_noise.values and "noise" in params:
        noisy = st.sel(with_noise=True, parameter="noise")
        out["noise_ST_by_gamma"] = [round(float(v), 3) for v in noisy.values]
    q = ds.zeta_quantile.sel(uq_method="pce")
    widths = {}
    for noise in ds.with_noise.values:
        w = (q.sel(with_noise=noise, quantile=0.95) - q.sel(with_noise=noise, quantile=0.05))
        widths["prediction" if noise else "confidence"] = [round(float(v), 4) for v in w.values]
    out["band_width_90"] = widths
    out["zeta_mean_mc"] = [round(float(v), 4) for v in
                           ds.zeta_mean.sel(uq_method="sobol", with_noise=False).values]
    out["pce_loo_error"] = [float(f"{v:.3g}") for v in
                            ds.pce_loo_error.sel(with_noise=False).values]
    out["pce_degree"] = [int(v) for v in ds.pce_degree.sel(with_noise=False).values]
    dis = ds.methods_disagree.sel(with_noise=False).any("parameter").values
    out["methods_disagree_gamma"] = [float(g) for g, d in zip(gamma, dis, strict=True) if d]
    out["st_conf_max_sobol"] = float(ds.ST_conf.sel(uq_method="sobol").max())
    out["st_conf_max_by_gamma"] = [round(float(v), 4) for v in ds.ST_conf.sel(
        uq_method="sobol").max(("with_noise", "parameter")).values]
    if "sobol_n_base" in ds:
        out["sobol_n_base"] = [int(v) for v in ds.sobol_n_base.values]
    target = json.loads(ds.attrs.get("sobol_settings", "{}")).get("target_st_conf")
    if target is not None:
        out["target_st_conf"] = float(target)
    out["n_evaluations"] = {str(m): int(v) for m, v in zip(ds.uq_method.values,
                                                           ds.n_evaluations.values, strict=True)}
    out["n_solves"] = {str(m): int(v) for m, v in zip(ds.uq_method.values,
                                                      ds.n_solves.values, strict=True)}
    out["n_failed_max"] = {str(m): int(ds.n_failed.sel(uq_method=m).max())
                           for m in ds.uq_method.values}
    out["valid_fraction_min"] = float(ds.valid_fraction.min())
    out["domain_treatment"] = ds.attrs.get("domain_treatment", "")
    loo_bad = ds.pce_loo_error.sel(with_noise=False).values > float(ds.attrs["max_loo_error"])
    out["pce_flagged_gamma"] = [float(g) for g, b in zip(gamma, loo_bad, strict=True) if b]
    return out


def _saltelli_size_line(config: StudyConfig, s: dict[str, Any]) -> str:
    """The Saltelli sample size(s) of a UQ study, in words."""
    sizes = s.get("sobol_n_base") or [config.sobol.n_base] * len(s["gamma"])
    reuse = (f"{s['n_solves']['sobol']} model solves after reusing rows that differ only in "
             "the noise")
    if s.get("target_st_conf") is None:
        return f"Saltelli N = {sizes[0]} ({s['n_evaluations']['sobol']} design rows, {reuse})"
    per = ", ".join(f"{g:g}: 2^{int(np.log2(n))}" for g, n in zip(s["gamma"], sizes,
                                                                   strict=True))
    return (f"Saltelli N per gamma, grown from {config.sobol.n_base} until every ST_conf < "
            f"{s.get('target_st_conf')} (cap {config.sobol.n_base_max}): {per} ({reuse})")


def uq_report(config: StudyConfig, ds: xr.Dataset, s: dict[str, Any],
              soil: str | None = None) -> str:
    """Markdown report of a UQ study (of one soil)."""
    gamma = ds.gamma.values
    params = [str(p) for p in ds.parameter.values]
    lines = [f"# {config.title}", "",
             f"Study `{config.name}` (kind `uq`), soil {soil or config.model.soil}, friction "
             f"{config.model.friction}, g = {config.model.gravity} m/s^2, "
             f"{config.model.rpm:g} rpm, H = {config.model.depth} m, seed {config.seed}.",
             _saltelli_size_line(config, s)
             + f"; PCE {config.pce.method} ({s['n_evaluations']['pce']} rows).",
             "", "## Domain", "",
             f"Treatment: `{s['domain_treatment']}`. Smallest valid fraction over gamma: "
             f"{_f(s['valid_fraction_min'])}; most failed rows at one gamma: "
             f"{s['n_failed_max']}.", "",
             "## Total Sobol' indices of zeta (Saltelli, model only)", "",
             "| gamma | " + " | ".join(params) + " |",
             "|---|" + "---|" * len(params)]
    st = ds.ST.sel(uq_method="sobol", with_noise=False)
    stc = ds.ST_conf.sel(uq_method="sobol", with_noise=False)
    for j, g in enumerate(gamma):
        cells = [f"{_f(float(st[j, k]), 2)} ± {_f(float(stc[j, k]), 2)}"
                 for k in range(len(params))]
        lines.append(f"| {g:g} | " + " | ".join(cells) + " |")
    lines += ["", "Ranking by mean ST per gamma band (model only): " + "; ".join(
        f"{band}: " + " > ".join(f"{p} ({v})" for p, v in r)
        for band, r in s["ranking_model_only"].items()), ""]
    if "noise_ST_by_gamma" in s:
        lines += ["## Share of the measurement noise", "",
                  "ST of the noise in zeta_obs per gamma: " + ", ".join(
                      f"{g:g}: {v}" for g, v in zip(gamma, s["noise_ST_by_gamma"],
                                                    strict=True)), ""]
    lines += ["## Bands on zeta(gamma) (PCE, 5-95 %)", "",
              "| gamma | mean (MC) | confidence width | prediction width | PCE degree | LOO |",
              "|---|---|---|---|---|---|"]
    pred = s["band_width_90"].get("prediction", [float("nan")] * len(gamma))
    for j, g in enumerate(gamma):
        lines.append(f"| {g:g} | {_f(s['zeta_mean_mc'][j])} | "
                     f"{_f(s['band_width_90']['confidence'][j])} | {_f(pred[j])} | "
                     f"{s['pce_degree'][j]} | {_g(s['pce_loo_error'][j])} |")
    lines += ["", "## Cross-check", "",
              "Gammas where Saltelli and PCE ST differ beyond their uncertainty: "
              + (", ".join(f"{g:g}" for g in s["methods_disagree_gamma"]) or "none") + ".",
              "Gammas where the PCE's LOO error exceeds the flag threshold (trust the Monte "
              "Carlo indices there): "
              + (", ".join(f"{g:g}" for g in s["pce_flagged_gamma"]) or "none") + ".",
              f"Largest Saltelli ST_conf: {_f(s['st_conf_max_sobol'])}; per gamma: "
              + ", ".join(f"{g:g}: {_f(v)}" for g, v in zip(gamma, s["st_conf_max_by_gamma"],
                                                            strict=True)) + ".", "",
              "Figures: " + ", ".join(f"`{Path(p).name}`" for p in s.get("figures", [])), ""]
    return "\n".join(lines)


def summarize_sweep(ds: xr.Dataset) -> dict[str, Any]:
    """rpm collapse, departure from the line and zeta at a few gammas."""
    out: dict[str, Any] = {}
    out["rpm_spread_max"] = {f"{fr}/{s}": round(float(ds.rpm_spread.sel(friction=fr, soil=s)
                                                      .max()), 4)
                             for fr in ds.friction.values for s in ds.soil.values}
    mid = ds.zeta.sel(friction="mu_i").isel(rpm=ds.sizes["rpm"] // 2)
    picks = [g for g in (2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0)
             if ds.gamma.min() <= g <= ds.gamma.max()]
    out["zeta_at"] = {str(s): {f"{g:g}": round(float(mid.sel(soil=s).interp(gamma=g)), 4)
                               for g in picks} for s in ds.soil.values}
    out["zeta_steady_at"] = {str(s): {f"{g:g}": round(float(ds.zeta_steady.sel(soil=s)
                                                             .interp(gamma=g)), 4)
                                      for g in picks} for s in ds.soil.values}
    gap = np.abs(mid - ds.zeta_steady)
    out["gamma_gap_exceeds"] = {}
    for tol in (0.01, 0.10):
        for s in ds.soil.values:
            over = np.flatnonzero(gap.sel(soil=s).values > tol)
            out["gamma_gap_exceeds"][f"{s}/{tol:g}"] = (float(ds.gamma[over[0]])
                                                       if over.size else None)
    out["n_not_ok"] = int((ds.status != 0).sum())
    return out


def sweep_report(config: StudyConfig, ds: xr.Dataset, s: dict[str, Any]) -> str:
    lines = [f"# {config.title}", "",
             f"zeta(gamma) of the transient model at H = {config.model.depth} m for soils "
             f"{', '.join(config.soils)} at {', '.join(f'{r:g}' for r in config.rpms)} rpm, "
             "both friction laws, with the steady line zeta_s (eq. prediction14) and the "
             f"{100 * config.noise.sigma:g} % measurement band (figs. expsample, expcomparison).",
             "", "| soil | gamma | zeta (mu(I), middle rpm) | zeta_s |", "|---|---|---|---|"]
    for soil, row in s["zeta_at"].items():
        for g, z in row.items():
            lines.append(f"| {soil} | {g} | {_f(z)} | {_f(s['zeta_steady_at'][soil][g])} |")
    lines += ["", "Largest spread of zeta over the rotation rates at equal gamma: " + ", ".join(
        f"{k}: {v:.4f}" for k, v in s["rpm_spread_max"].items()) + ".",
        "Smallest grid gamma where the transient zeta (mu(I)) departs from the line by more "
        "than tol: " + ", ".join(f"{k}: {_g(v) if v else '> grid'}"
                                 for k, v in s["gamma_gap_exceeds"].items()) + ".",
        f"Points with a status other than ok: {s['n_not_ok']}.", "",
        "Figures: " + ", ".join(f"`{Path(p).name}`" for p in s.get("figures", [])), ""]
    return "\n".join(lines)


def summarize_transients(ds: xr.Dataset) -> dict[str, Any]:
    """Claims of figs. IOvel, liu-2, liu-3 in numbers."""
    out: dict[str, Any] = {"speed_mm_per_min": ds.speed.values.tolist()}
    h = ds.depth.values
    deep = h >= 0.5 * h.max()
    slopes, r2 = [], []
    for v in ds.speed.values:
        p = ds.pressure.sel(speed=v).values[deep]
        coef = np.polyfit(h[deep], p, 1)
        fit = np.polyval(coef, h[deep])
        slopes.append(float(coef[0]))
        r2.append(float(1 - np.sum((p - fit) ** 2) / np.sum((p - p.mean()) ** 2)))
    out["pressure_slope_Pa_per_m"] = [round(x, 1) for x in slopes]
    out["pressure_R2_deep_half"] = [round(x, 6) for x in r2]
    out["friction_min_N"] = [float(f"{x:.3g}") for x in ds.friction_force.min("depth").values]
    out["friction_end_N"] = [round(float(x), 4) for x in ds.friction_force.isel(depth=-1).values]
    out["torque_end_Nm"] = [round(float(x), 3) for x in ds.torque.isel(depth=-1).values]
    out["u_i_over_v_end"] = [round(float(x), 4) for x in ds.u_i_over_v.isel(depth=-1).values]
    out["tan_theta_end"] = [round(float(x), 4) for x in ds.tan_theta.isel(depth=-1).values]
    out["zeta_end"] = [round(float(x), 4) for x in ds.zeta_end.values]
    out["gamma"] = [round(float(x), 3) for x in ds.gamma.values]
    return out


def transients_report(config: StudyConfig, ds: xr.Dataset, s: dict[str, Any]) -> str:
    lines = [f"# {config.title}", "",
             f"Soil-{config.model.soil}, {config.model.rpm:g} rpm, friction "
             f"{config.model.friction}: profiles against depth (figs. IOvel, liu-2, liu-3).", "",
             "| v [mm/min] | gamma | zeta(H) | u_i/v at H | tan(theta) at H | dP/dh [Pa/m] "
             "(R^2, h > H/2) | min Fr [N] | Fr(H) [N] | T(H) [N m] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for j, v in enumerate(s["speed_mm_per_min"]):
        lines.append(f"| {v:g} | {s['gamma'][j]:g} | {s['zeta_end'][j]} | "
                     f"{s['u_i_over_v_end'][j]} | {s['tan_theta_end'][j]} | "
                     f"{s['pressure_slope_Pa_per_m'][j]:.0f} ({s['pressure_R2_deep_half'][j]}) | "
                     f"{s['friction_min_N'][j]} | {s['friction_end_N'][j]} | "
                     f"{s['torque_end_Nm'][j]} |")
    lines += ["", "P grows linearly with depth once the flow is steady and faster at larger v; "
              "Fr dips negative in the first centimetres and then grows, smaller at larger v; "
              "T grows with depth and with v (the table gives the numbers).", "",
              "`unify.png` plots the transient zeta against Gamma = zeta_s (fig. unify).", "",
              "Figures: " + ", ".join(f"`{Path(p).name}`" for p in s.get("figures", [])), ""]
    return "\n".join(lines)


def summarize_breakdown(ds: xr.Dataset) -> dict[str, Any]:
    out: dict[str, Any] = {"gamma_break": {}, "ranking": {}, "depth_to_line_m": {}}
    for soil in ds.soil.values:
        for g in ds.gravity.values:
            for tol in ds.tol.values:
                key = f"Soil-{soil} g={g:g} tol={tol:g}"
                q = ds.gamma_break_quantile.sel(soil=soil, gravity=g, tol=tol).values
                out["gamma_break"][key] = {
                    "median": round(float(q[1]), 2), "q05": round(float(q[0]), 2),
                    "q95": round(float(q[2]), 2),
                    "nominal": round(float(ds.gamma_break_nominal.sel(
                        soil=soil, gravity=g, tol=tol)), 2),
                    "censored": round(float(ds.gamma_break_censored_fraction.sel(
                        soil=soil, gravity=g, tol=tol)), 3)}
                st = ds.ST.sel(soil=soil, gravity=g, tol=tol)
                order = sorted(ds.parameter.values, key=lambda p: -float(st.sel(parameter=p)))
                out["ranking"][key] = [(str(p), round(float(st.sel(parameter=p)), 3))
                                       for p in order]
                d = ds.depth_to_line.sel(soil=soil, gravity=g, tol=tol)
                out["depth_to_line_m"][key] = {f"{gg:g}": (None if not np.isfinite(x)
                                                           else round(float(x), 4))
                                               for gg, x in zip(ds.depth_gamma.values,
                                                                d.values, strict=True)}
    out["n_failed"] = int(ds.n_failed.sum())
    out["n_evaluations"] = int(ds.n_evaluations)
    return out


def breakdown_report(config: StudyConfig, ds: xr.Dataset, s: dict[str, Any]) -> str:
    lines = [f"# {config.title}", "",
             "gamma_break(tol) is the smallest gamma at which |zeta - zeta_s| exceeds tol "
             "(interpolated on the gamma grid); over the input uncertainty (Saltelli design, "
             f"N = {config.sobol.n_base}), its median and 90 % interval, its value at the "
             "nominal inputs, and the total Sobol' indices of log(gamma_break).", "",
             "| case | median | 5-95 % | nominal | censored | ST ranking |",
             "|---|---|---|---|---|---|"]
    for key, v in s["gamma_break"].items():
        rank = ", ".join(f"{p} {x}" for p, x in s["ranking"][key])
        lines.append(f"| {key} | {v['median']} | {v['q05']}-{v['q95']} | {v['nominal']} | "
                     f"{v['censored']} | {rank} |")
    lines += ["", "Depth [m] beyond which the running zeta(h) stays within tol of the line "
              "(nominal inputs; n/a: not within H):", "",
              "| case | " + " | ".join(f"gamma {g:g}" for g in ds.depth_gamma.values) + " |",
              "|---|" + "---|" * ds.sizes["depth_gamma"]]
    for key, d in s["depth_to_line_m"].items():
        lines.append(f"| {key} | " + " | ".join(_g(x) if x is not None else "n/a"
                                                for x in d.values()) + " |")
    n_rows = s["n_evaluations"] // ds.sizes["gamma"]
    lines += ["", f"Design rows excluded (outside the domain, or failed, at some gamma): "
              f"{s['n_failed']} of {n_rows} ({s['n_evaluations']} solves); see "
              "`domain_treatment` in the dataset.", "",
              "Figures: " + ", ".join(f"`{Path(p).name}`" for p in s.get("figures", [])), ""]
    return "\n".join(lines)


def tradeoffs_report(config: StudyConfig, captions: dict[str, str], s: dict[str, Any]) -> str:
    lines = [f"# {config.title}", ""]
    for name, text in captions.items():
        lines += [f"## {name}", "", text, ""]
    lines += ["## Summary", "", "```json", json.dumps(s, indent=1, default=str), "```", ""]
    return "\n".join(lines)


def write_results_readme(out_dir: str | Path) -> Path:
    """Rebuild ``out_dir/README.md`` from every ``*/summary.json`` below it."""
    from .runner import write_text_atomic

    out_dir = Path(out_dir)
    lines = ["# Results", "",
             "Generated by `auger-uq run` from the study files in `studies/`; every number "
             "below is read from the studies' `summary.json` files. Regenerate all of them "
             "with the command in the top-level README.", ""]
    for path in sorted(out_dir.glob("*/summary.json")):
        s = json.loads(path.read_text())
        name = s.get("study", path.parent.name)
        lines += [f"## {name} ({s.get('kind', '?')}, {s.get('run_seconds', '?')} s)", ""]
        lines += _findings(s)
        lines += ["", f"Details: [`{name}/report.md`]({name}/report.md)", ""]
    return write_text_atomic(out_dir / "README.md", "\n".join(lines))


def _findings(s: dict[str, Any]) -> list[str]:
    kind = s.get("kind")
    out = []
    if kind == "uq" and "by_soil" in s:
        for soil, part in s["by_soil"].items():
            out.append(f"- **Soil-{soil}**")
            out += ["  " + line for line in _findings({**part, "kind": "uq"})]
    elif kind == "uq":
        conf = s.get("st_conf_max_sobol")
        sizes = s.get("sobol_n_base")
        grown = (f"; Saltelli N {min(sizes)} to {max(sizes)} by gamma, grown until ST_conf < "
                 f"{s['target_st_conf']}" if sizes and "target_st_conf" in s else "")
        out.append("- what drives zeta (Saltelli ST without noise, mean over each gamma band"
                   + (f"; largest ST_conf {conf:.3f}" if conf is not None else "")
                   + grown + "):")
        if conf is not None and conf > UNRESOLVED_CONF:
            out.append(f"  - (ST_conf above {UNRESOLVED_CONF} somewhere: the ranking is not "
                       "resolved at this sample size where the indices are close)")
        bands = sorted(s["ranking_model_only"].items(), key=lambda kv: _band_order(kv[0]))
        for band, r in bands:
            out.append(f"  - {band}: " + " > ".join(f"{p} (ST {v})" for p, v in r))
        if "noise_ST_by_gamma" in s:
            ns = s["noise_ST_by_gamma"]
            out.append(f"- share of variance of zeta_obs carried by the 10 % noise (ST): "
                       f"{min(ns):.2f} to {max(ns):.2f} over gamma {s['gamma'][0]:g}-"
                       f"{s['gamma'][-1]:g}")
        w = s["band_width_90"]
        pick = sorted({0, len(s["gamma"]) // 2, len(s["gamma"]) - 1})
        out.append("- 90 % band widths (confidence / prediction): " + "; ".join(
            f"gamma {s['gamma'][j]:g}: {w['confidence'][j]:.3f} / "
            f"{w.get('prediction', [float('nan')] * len(s['gamma']))[j]:.3f}" for j in pick))
        flagged = ", ".join(f"{g:g}" for g in s["pce_flagged_gamma"]) or "none"
        disagree = ", ".join(f"{g:g}" for g in s["methods_disagree_gamma"]) or "none"
        out.append(f"- PCE flagged (LOO above threshold) at gamma: {flagged}; methods "
                   f"disagree at: {disagree}")
        out.append(f"- smallest valid fraction {s['valid_fraction_min']:.3f} "
                   f"(treatment {s['domain_treatment']})")
    elif kind == "sweep":
        out.append("- spread over 80/120/160 rpm at equal gamma: " + ", ".join(
            f"{k} {v:.4f}" for k, v in s["rpm_spread_max"].items()))
        out.append("- first grid gamma where the transient leaves the line by more than tol: "
                   + ", ".join(f"{k}: {v if v is not None else '> grid'}"
                               for k, v in s["gamma_gap_exceeds"].items()))
    elif kind == "transients":
        out.append(f"- v = {s['speed_mm_per_min']} mm/min: dP/dh = "
                   f"{s['pressure_slope_Pa_per_m']} Pa/m (R^2 {s['pressure_R2_deep_half']}), "
                   f"Fr(H) = {s['friction_end_N']} N, T(H) = {s['torque_end_Nm']} N m, "
                   f"zeta(H) = {s['zeta_end']}")
    elif kind == "breakdown":
        for key, v in s["gamma_break"].items():
            depth = s.get("depth_to_line_m", {}).get(key, {})
            reach = ", ".join(f"{g}: {'> H' if d is None else f'{d:g}'}"
                              for g, d in sorted(depth.items(), key=lambda kv: float(kv[0])))
            out.append(f"- {key}: gamma_break median {v['median']} (90 % {v['q05']}-"
                       f"{v['q95']}), driver {s['ranking'][key][0][0]}"
                       + (f"; depth [m] to stay within tol at gamma {reach}" if reach else ""))
    elif kind == "tradeoffs":
        out += _tradeoff_findings(s)
    return out


UNRESOLVED_CONF = 0.05
"""Largest ST_conf above which the results README warns that a ranking is not resolved."""


def _band_order(name: str) -> int:
    names = [band for _, _, band in _BAND_EDGES]
    return names.index(name) if name in names else len(names)


def _ms(seconds: float | None) -> str:
    return "none <= 1e-6" if seconds is None else f"{1e3 * seconds:.3g} ms"


def _tradeoff_findings(s: dict[str, Any]) -> list[str]:
    """The tradeoffs study's summary in sentences (speed against accuracy, UQ cost, ladder)."""
    out = []
    for scene, wp in s.get("work_precision", {}).items():
        methods = wp.get("methods", {})
        fastest = sorted(((m, v.get("fastest_seconds_error_le_1e-6")) for m, v in
                          methods.items()), key=lambda mv: (mv[1] is None, mv[1] or 0.0))
        out.append(f"- one solve, {scene} case (Soil-{wp.get('soil')}, gamma {wp.get('gamma')}):"
                   " fastest run with |zeta error| <= 1e-6: "
                   + ", ".join(f"{m} {_ms(t)}" for m, t in fastest))
    for scene, c in s.get("uq_accuracy_cost", {}).items():
        pce = c.get("pce", {})
        cost = [f"Saltelli {c.get('saltelli_evaluations_for_error_le_0.01') or 'not within 0.01'}"]
        cost += [f"PCE {m} {v.get('evaluations_for_error_le_0.01') or 'not within 0.01'}"
                 for m, v in pce.items()]
        out.append(f"- UQ cost, {scene} scene (Soil-{c.get('soil')}, gamma {c.get('gamma')}): "
                   "model evaluations for total indices within 0.01 of the reference: "
                   + ", ".join(cost) + f"; trust {c.get('trust')}")
    ladder = s.get("ladder", {})
    for soil, part in ladder.get("by_soil", {}).items():
        rungs = part.get("fraction_per_rung", {})
        out.append(f"- model ladder, Soil-{soil}, accuracy {ladder.get('accuracy')}: share of "
                   "points per model " + ", ".join(f"{k} {v:.2f}" for k, v in rungs.items())
                   + f"; time saved {100 * part.get('time_saved_fraction_measured', 0):.1f} % "
                   f"(measured); largest validation error "
                   f"{part.get('validation_max_actual_error', float('nan')):.2g}")
    return out
