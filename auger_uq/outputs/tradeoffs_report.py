"""The ``tradeoffs`` kind's summary and report, from its three datasets (solver work
against precision, UQ accuracy against cost, the ladder of models)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq._base.status import STATUS_MEANINGS, Status, valid_result
from auger_uq.outputs.files import load_groups
from auger_uq.outputs.report import (
    StudyHeader,
    _fmt,
    figures_section,
)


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



def _num(x: Any) -> float | None:
    """A finite number as a float, anything else (NaN, inf, None) as None (JSON null)."""
    return float(x) if x is not None and np.isfinite(x) else None



def summarize_tradeoffs(parts: dict[str, xr.Dataset]) -> dict[str, Any]:
    """The numbers of the three tradeoff datasets a reader needs (JSON-serialisable)."""
    wp = parts["work_precision"]
    return {"work_precision": summarize_work_precision(wp),
            "uq_accuracy_cost": summarize_uq_accuracy_cost(parts["uq_accuracy_cost"]),
            "ladder": summarize_ladder(parts["ladder"]),
            "quick": bool(wp.attrs["quick"]), "seed": int(wp.attrs["seed"])}



def _wp_method(d: xr.Dataset, method: str) -> dict[str, Any]:
    sel = d.method.values == method
    ok = d.status.values[sel] == Status.OK
    err, sec = d.error.values[sel], d.seconds_per_sample.values[sel]
    item: dict[str, Any] = {"finished": int(ok.sum()), "runs": int(sel.sum())}
    if ok.any():
        good = ok & (err <= 1e-6)
        item["fastest_seconds_error_le_1e-6"] = float(sec[good].min()) if good.any() else None
        item["min_error"] = float(err[ok].min())
        item["seconds_range"] = [float(sec[ok].min()), float(sec[ok].max())]
    else:
        item["reasons"] = sorted(set(d.reason.values[sel].tolist()))
    if method == "RK45":
        item["runs_detail"] = [
            {"rtol": float(d.rtol[j]), "status": STATUS_MEANINGS[int(d.status[j])],
             "seconds": float(d.seconds_per_sample[j]), "error": _num(d.error[j]),
             "budget_seconds": float(d.time_budget[j]), "n_rhs": int(d.n_rhs[j])}
            for j in np.flatnonzero(sel)]
    return item



def summarize_work_precision(ds: xr.Dataset) -> dict[str, Any]:
    """Per case: reference, and per method the fastest run with error <= 1e-6."""
    out: dict[str, Any] = {}
    j = int(ds.attrs["batch_default_run"])
    for case in ds.case.values:
        d = ds.sel(case=case)
        out[str(case)] = {
            "soil": d.soil.item(), "gamma": float(d.gamma),
            "reference_zeta": float(d.zeta_reference),
            "reference_seconds": float(d.seconds_reference),
            "methods": {str(m): _wp_method(d, m) for m in dict.fromkeys(d.method.values)},
            "batch_default": {"rtol": float(d.rtol[j]),
                              "seconds_per_sample": float(d.seconds_per_sample[j]),
                              "error": _num(d.error[j])}}
    return out



def _uq_pce_summary(d: xr.Dataset) -> tuple[dict[str, Any], tuple[str, int, float] | None]:
    """Per PCE method: evaluations to error <= 0.01, smallest errors; the best LOO fit."""
    pce: dict[str, Any] = {}
    best = None
    for m in d.pce_method.values:
        dm = d.sel(pce_method=m)
        err, loo = dm.pce_st_error.values, dm.pce_loo_error.values
        ok = np.flatnonzero(err <= 0.01)
        pce[str(m)] = {
            "evaluations_for_error_le_0.01": int(dm.pce_n_evaluations.values[ok[0]])
            if ok.size else None,
            "min_error": float(np.nanmin(err)) if np.isfinite(err).any() else None,
            "min_loo_error": float(np.nanmin(loo)) if np.isfinite(loo).any() else None,
            "fitted_degrees": [int(g) for g in dm.degree.values[dm.pce_fitted.values]],
            "flagged_degrees": [int(g) for g in dm.degree.values[dm.pce_flagged.values]]}
        if np.isfinite(loo).any() and (best is None or np.nanmin(loo) < best[2]):
            best = (str(m), int(dm.degree.values[int(np.nanargmin(loo))]),
                    float(np.nanmin(loo)))
    return pce, best



def _uq_message(all_flagged: bool, best: tuple[str, int, float] | None,
                max_loo: float) -> str:
    if all_flagged:
        loo = best[2] if best else math.inf
        return (f"PCE flagged at every degree (best LOO error {loo:.3g} > {max_loo:g} or "
                "design outside the domain): trust the Monte Carlo (Saltelli) indices here.")
    if best:
        return (f"PCE reliable (best LOO error {best[2]:.3g} at {best[0]} degree {best[1]}); "
                "PCE and Saltelli both usable.")
    return "no PCE fitted"



def summarize_uq_accuracy_cost(ds: xr.Dataset) -> dict[str, Any]:
    """Per case: the reference, Saltelli's and PCE's cost to error 0.01, which to trust."""
    out: dict[str, Any] = {}
    for case in ds.case.values:
        d = ds.sel(case=case)
        med = d.saltelli_st_error.median("replicate", skipna=True).values
        below = np.flatnonzero(med <= 0.01)
        pce, best = _uq_pce_summary(d)
        all_flagged = bool(d.pce_flagged.values.all())
        out[str(case)] = {
            "soil": d.soil.item(), "gamma": float(d.gamma),
            "zeta_p5_p50_p95": [_num(v) for v in d.zeta_percentiles.values],
            "ST_reference": {str(p): float(v) for p, v in zip(d.parameter.values,
                                                               d.ST_reference.values,
                                                               strict=True)},
            "ST_reference_conf_max": float(np.nanmax(d.ST_reference_conf.values)),
            "reference_blocks_used": int(d.reference_blocks_used),
            "reference_n_points": int(ds.attrs["reference_n_base"]) * (ds.sizes["parameter"]
                                                                        + 2),
            "reference_excluded_by_status": {STATUS_MEANINGS[s]: int(v) for s, v in
                                             enumerate(d.reference_n_excluded.values) if v},
            "saltelli_median_error_by_N": {str(int(n)): _num(e)
                                           for n, e in zip(d.n_base.values, med, strict=True)},
            "saltelli_error_at_largest_N": _num(med[-1]),
            "saltelli_evaluations_for_error_le_0.01": int(
                d.saltelli_n_evaluations.values[below[0]]) if below.size else None,
            "saltelli_negative_s1_unflagged": int(np.maximum(
                d.saltelli_negative_s1_unflagged.values, 0).sum()),
            "saltelli_negative_s1_total": int(np.maximum(d.saltelli_negative_s1.values,
                                                         0).sum()),
            "pce": pce, "pce_best": {"method": best[0], "degree": best[1],
                                     "loo_error": best[2]} if best else None,
            "pce_all_flagged": all_flagged,
            "trust": "saltelli" if all_flagged else "pce or saltelli",
            "message": _uq_message(all_flagged, best, float(ds.attrs["max_loo_error"]))}
    return out



def _ladder_soil(ds: xr.Dataset, soil: str) -> dict[str, Any]:
    """The ladder's validation numbers of one soil, from its dataset."""
    d = ds.sel(soil=soil)
    names = [str(n) for n in ds.rung_name.values]
    rung, est = d.rung.values, d.rung_error_estimate.values
    n_eval = int((rung >= 0).sum())
    zeta, top = d.zeta.values, d.zeta_top.values
    both = (valid_result(zeta, d.point_status.values)
            & valid_result(top, d.top_status.values))
    e_ok, est_ok = np.abs(zeta - top)[both], est[both]
    t_top, t_lad = float(d.seconds_top_everywhere), float(d.seconds_ladder)
    cal = float(d.calibration_seconds)
    return {
        "fraction_per_rung": {n: (float((rung == r).sum() / n_eval) if n_eval else None)
                              for r, n in enumerate(names)},
        "n_points": int(rung.size), "n_evaluated": n_eval,
        "seconds_top_everywhere_measured": t_top, "seconds_ladder_measured": t_lad,
        "time_saved_fraction_measured": 1.0 - t_lad / t_top,
        "time_saved_fraction_estimate": _num(d.time_saved_estimate),
        "calibration_seconds": cal,
        "break_even_points": cal / ((t_top - t_lad) / n_eval) if t_top > t_lad else None,
        "validation_max_actual_error": float(e_ok.max()) if e_ok.size else None,
        "validation_points_over_accuracy": int((e_ok > float(ds.attrs["accuracy"])).sum()),
        "validation_points_over_estimate": int((e_ok > est_ok).sum()),
        "validation_max_error_to_estimate": float(np.max(e_ok / est_ok)) if e_ok.size else None,
        "n_by_reason": _count_flags(d.rung_reason),
        "n_by_status": _count_flags(d.point_status),
        "accuracy_sweep": {f"{a:g}": {
            "fraction_per_rung": {n: float(d.sweep_fraction.sel(accuracy=a).values[r])
                                  for r, n in enumerate(names)},
            "time_saved_fraction_estimate": _num(d.sweep_time_saved_estimate.sel(accuracy=a))}
            for a in ds.accuracy.values},
    }



def _count_flags(var: xr.DataArray) -> dict[str, int]:
    """Entries of a CF flag variable per flag meaning (every meaning, zeros included)."""
    meanings = var.attrs["flag_meanings"].split()
    return {m: int((var.values == v).sum()) for v, m in zip(var.attrs["flag_values"], meanings,
                                                            strict=True)}



def summarize_ladder(ds: xr.Dataset) -> dict[str, Any]:
    """Rung shares, measured time saved and validation errors per soil."""
    return {"accuracy": float(ds.attrs["accuracy"]),
            "gamma_grid": [float(g) for g in ds.gamma.values],
            "n_validation_rows": int(ds.sizes["sample"]),
            "by_soil": {str(s): _ladder_soil(ds, s) for s in ds.soil.values}}



def _reach(n: int | None) -> str:
    return f"{n}" if n else "not reached"



def _wp_section(s: dict[str, Any]) -> list[str]:
    budgets = {r["budget_seconds"] for c in s.values()
               for r in c["methods"].get("RK45", {}).get("runs_detail", [])}
    budget = f" or {max(budgets):g} s" if budgets and max(budgets) < 600 else ""
    lines = ["## Integrator work-precision", "",
             "Error of zeta against the reference solver (LSODA, rtol 1e-10, atol 1e-13) "
             "versus wall time per sample, mu(I) friction. Batch-solver times are per sample "
             "on one thread; explicit RK45 runs under a budget of 10^6 right-hand-side "
             f"evaluations{budget}.", "",
             "| case | method | runs finished | fastest run with error <= 1e-6 [s] | "
             "smallest error |", "|---|---|---|---|---|"]
    for case, c in s.items():
        for m, v in c["methods"].items():
            lines.append(f"| {case} (Soil-{c['soil']}, gamma {c['gamma']:g}) | {m} | "
                         f"{v['finished']} of {v['runs']} | "
                         f"{_fmt(v.get('fastest_seconds_error_le_1e-6'), '.2g')} | "
                         f"{_fmt(v.get('min_error'), '.1e')} |")
    lines.append("")
    for case, c in s.items():
        rk = [(f"rtol {r['rtol']:.0e} finished in {r['seconds']:.0f} s ({r['n_rhs']} "
               f"right-hand sides, error {_fmt(r['error'], '.1e')})") if r["status"] == "ok"
              else (f"rtol {r['rtol']:.0e} stopped by its budget after {r['n_rhs']} "
                    f"right-hand sides and {r['seconds']:.2g} s (status {r['status']})")
              for r in c["methods"].get("RK45", {}).get("runs_detail", [])]
        bd = c["batch_default"]
        lsoda = c["methods"].get("LSODA", {}).get("fastest_seconds_error_le_1e-6")
        speed = (f", {lsoda / bd['seconds_per_sample']:.0f} times faster than the fastest "
                 "LSODA run with error <= 1e-6" if lsoda and bd["error"] is not None
                 and bd["error"] <= 1e-6 else "")
        lines.append(f"- **{case}**: reference zeta {c['reference_zeta']:.6f} "
                     f"({c['reference_seconds']:.2f} s); RK45 " + ", ".join(rk)
                     + f"; the batch default (rtol {bd['rtol']:g}) costs "
                     f"{_fmt(bd['seconds_per_sample'], '.2g')} s per sample at error "
                     f"{_fmt(bd['error'], '.1e')}{speed}.")
    return lines + [""]



def _uq_cost_section(s: dict[str, Any], ds: xr.Dataset) -> list[str]:
    n_ref = int(ds.attrs["reference_n_base"])
    lines = ["## UQ accuracy against cost", "",
             "Largest error over the four inputs (mu_s, mu_0, eta, I_0; default priors) of "
             f"the total Sobol' index ST against a Saltelli reference (N = {n_ref}, "
             f"{n_ref * (ds.sizes['parameter'] + 2)} solves, its own seed), versus the number "
             "of model evaluations: Saltelli as the median over independent replicates, PCE "
             "by degree; a PCE is flagged when its LOO error exceeds "
             f"{float(ds.attrs['max_loo_error']):g}, an index is unreliable, or more than "
             f"{100 * float(ds.attrs['max_extrapolated_fraction']):g} % of its design is "
             "outside the domain.", "",
             "| case | zeta 5-95 % | reference points excluded | evaluations to error <= "
             "0.01: Saltelli | PCE projection | PCE regression | trust |",
             "|---|---|---|---|---|---|---|"]
    for case, c in s.items():
        q = c["zeta_p5_p50_p95"]
        n_excl = sum(c["reference_excluded_by_status"].values())
        pce = c["pce"]
        lines.append(
            f"| {case} (Soil-{c['soil']}, gamma {c['gamma']:g}) | {_fmt(q[0], '.3f')}-"
            f"{_fmt(q[2], '.3f')} | {n_excl} of {c['reference_n_points']} | "
            f"{_reach(c['saltelli_evaluations_for_error_le_0.01'])} | "
            f"{_reach(pce['projection']['evaluations_for_error_le_0.01'])} | "
            f"{_reach(pce['regression']['evaluations_for_error_le_0.01'])} | {c['trust']} |")
    lines.append("")
    for case, c in s.items():
        agree, conf = c["saltelli_error_at_largest_N"], c["ST_reference_conf_max"]
        ratio = (f" (the reference's i.i.d. bootstrap half-width, {conf:.1e}, is "
                 f"{conf / agree:.0f} times larger: it does not see the faster convergence of "
                 "scrambled Sobol' points)" if agree and conf > 3 * agree else "")
        excl = ", ".join(f"{k} {v}" for k, v in c["reference_excluded_by_status"].items())
        pce = "; ".join(
            f"{m}: smallest error {_fmt(v['min_error'], '.1e')}, smallest LOO error "
            f"{_fmt(v['min_loo_error'], '.1e')}"
            + ("" if v["fitted_degrees"] else " (no fit: quadrature nodes outside the domain)")
            for m, v in c["pce"].items())
        largest = max(int(n) for n in c["saltelli_median_error_by_N"])
        lines.append(f"- **{case}**: at N = {largest} Saltelli differs from the independent "
                     f"reference by {_fmt(agree, '.1e')}{ratio}; PCE {pce}. "
                     + (f"Excluded reference points by status: {excl}. " if excl else "")
                     + c["message"])
    return lines + [""]



def _ladder_section(s: dict[str, Any]) -> list[str]:
    g = s["gamma_grid"]
    lines = ["## Ladder of models", "",
             f"Accuracy {s['accuracy']:g} in zeta: a lower rung (the steady line, the "
             "constant-mu transient) serves a point only where its calibrated error bound "
             "against the mu(I) transient is within the accuracy. Checked on a fresh sample: "
             f"{s['n_validation_rows']} rows from the default priors at {len(g)} gamma from "
             f"{g[0]:g} to {g[-1]:g}.", "",
             "| soil | steady | constant | mu(I) | points | time ladder / mu(I) everywhere "
             "[s] | saved | calibration [s] | break-even [points] | largest actual error | "
             "above accuracy | above estimate | largest error / estimate |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for soil, c in s["by_soil"].items():
        f = c["fraction_per_rung"]
        lines.append(
            f"| {soil} | " + " | ".join(_fmt(None if f[n] is None else 100 * f[n], ".1f")
                                        + " %" for n in ("steady", "constant", "mu_i"))
            + f" | {c['n_evaluated']} | {c['seconds_ladder_measured']:.2f} / "
            f"{c['seconds_top_everywhere_measured']:.2f} | "
            f"{100 * c['time_saved_fraction_measured']:.0f} % | "
            f"{c['calibration_seconds']:.0f} | {_fmt(c['break_even_points'], '.2g')} | "
            f"{_fmt(c['validation_max_actual_error'], '.1e')} | "
            f"{c['validation_points_over_accuracy']} | {c['validation_points_over_estimate']} | "
            f"{_fmt(c['validation_max_error_to_estimate'], '.2f')} |")
    lines += ["", "The same sample at other accuracies (selection only, time saved estimated "
              "from the calibration's cost per point):", "",
              "| soil | accuracy | steady | constant | mu(I) | time saved (estimate) |",
              "|---|---|---|---|---|---|"]
    for soil, c in s["by_soil"].items():
        for acc, v in c["accuracy_sweep"].items():
            f, saved = v["fraction_per_rung"], v["time_saved_fraction_estimate"]
            lines.append(f"| {soil} | {acc} | " + " | ".join(
                f"{100 * f[n]:.1f} %" for n in ("steady", "constant", "mu_i"))
                + f" | {_fmt(None if saved is None else 100 * saved, '.0f')} % |")
    return lines + [""]



def tradeoffs_report(parts: dict[str, xr.Dataset], s: dict[str, Any]) -> str:
    """Markdown report of a tradeoffs study, from its datasets and their summary."""
    head = StudyHeader.of(parts["work_precision"].attrs)
    lines = [f"# {head.title}", "",
             f"Study `{head.name}` (kind `tradeoffs`), seed {head.seed}, "
             + ("quick (small) designs" if s["quick"] else "full designs")
             + f". Datasets: the groups {', '.join(f'`{p}`' for p in parts)} of "
             f"`{head.name}.nc`. Times are wall-clock measurements of this run, on "
             f"{parts['work_precision'].attrs['machine_cpus']} cores.", ""]
    found = [line.removeprefix("- ") for line in _tradeoff_findings(s)]
    lines[2:2] = ["## Findings", "", *(f"{t[:1].upper()}{t[1:]}." for t in found), ""]
    lines += _wp_section(s["work_precision"])
    lines += _uq_cost_section(s["uq_accuracy_cost"], parts["uq_accuracy_cost"])
    lines += _ladder_section(s["ladder"])
    return "\n".join(lines + figures_section(s.get("figures", [])))


findings = _tradeoff_findings


def load(path: str | Path) -> dict[str, xr.Dataset]:
    """The study's datasets, by group, as its report reads them."""
    return load_groups(path)[1]


render = tradeoffs_report
