"""The report of a ``plan`` study, from its dataset and summary alone.

The summary gives the labels (the recommended point's rpm and speed, the binding
constraint and where it binds); every number is read from the dataset at those labels
(``ds[var].sel(rpm=..., speed=...)``), so the report is a view of ``NAME.nc``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import xarray as xr

from auger_uq.outputs.report import _fmt, figures_section


def _num(x: float, fmt: str = ".3g") -> str:
    return "NaN (not defined: among the failed samples)" if not math.isfinite(x) else \
        format(x, fmt)


def _at(ds: xr.Dataset, point: dict[str, Any]) -> xr.Dataset:
    return ds.sel(rpm=point["rpm"], speed=point["speed"])


def _depth(ds: xr.Dataset) -> float:
    return float(json.loads(ds.attrs["study_settings"])["depth"])


def recommendation_sentence(ds: xr.Dataset, s: dict[str, Any]) -> str:
    """The report's first sentence: where to drill, or that no point qualifies.

    Parameters
    ----------
    ds : xarray.Dataset
        The plan's dataset.
    s : dict
        Its summary (``recommended``: the point's labels, or None).

    Returns
    -------
    str
        e.g. "drill at 120 rpm and 90 mm/min: P(zeta >= 0.6) = 0.962 [0.955, 0.969],
        torque 95 % quantile 11.8 N m, 11.1 min to 1 m".
    """
    zmin = float(ds.attrs["zeta_min"])
    rec = s.get("recommended")
    if not rec:
        return (f"No point of the grid meets every constraint (P(zeta >= {zmin:g}) with a "
                f"lower bound of at least {float(ds.attrs['probability']):g}"
                + _limits_text(ds) + "): " + binding_sentence(ds, s))
    at = _at(ds, rec)
    return (f"drill at {float(at.rpm):g} rpm and {float(at.speed):g} mm/min: "
            f"P(zeta >= {zmin:g}) = {float(at.p_success):.3f} "
            f"[{float(at.p_success_lower):.3f}, {float(at.p_success_upper):.3f}], "
            f"torque 95 % quantile {_num(float(at.torque_q95))} N m, "
            f"{float(at.drill_time):.3g} min to {_depth(ds):g} m")


def _limits_text(ds: xr.Dataset) -> str:
    parts = []
    if ds.attrs["torque_max"] != "none":
        parts.append(f", a torque 95 % quantile within {float(ds.attrs['torque_max']):g} N m")
    if ds.attrs["time_max"] != "none":
        parts.append(f", a drilling time within {float(ds.attrs['time_max']):g} min")
    return "".join(parts)


_WHAT = {"probability": ("the lower bound of P(zeta >= {z})", "{v:.3f}", "below", "",
                         "p_success_lower"),
         "torque": ("the torque 95 % quantile", "{v:.4g} N m", "above", " N m", "torque_q95"),
         "time": ("the drilling time", "{v:.4g} min", "above", " min", "drill_time")}
_LIMIT = {"probability": "probability", "torque": "torque_max", "time": "time_max"}


def binding_sentence(ds: xr.Dataset, s: dict[str, Any]) -> str:
    """Which constraint binds, and by how much, read at the labels of ``s["binding"]``."""
    b = s["binding"]
    c = b["constraint"]
    if c == "grid":
        return ("the fastest speed of the grid qualifies: a faster drive may too (extend the "
                "[plan] speed range).")
    if c == "several":
        return ("no single constraint binds: relaxing any one of them alone admits no point "
                "(" + ", ".join(f"{k}: smallest shortfall {v:.3g}" for k, v in
                               b.get("each", {}).items()) + ").")
    what, fmt, side, unit, var = _WHAT[c]
    at = _at(ds, b)
    value = float(at[var])
    limit = float(ds.attrs[_LIMIT[c]])
    short = abs(value - limit)
    faster = "a faster point" if s.get("recommended") else "a point"
    return (f"the {c} constraint binds: {faster} ({float(at.rpm):g} rpm, "
            f"{float(at.speed):g} mm/min, {float(at.drill_time):.3g} min) meets the others, "
            f"but {what.format(z=ds.attrs['zeta_min'])} there is "
            f"{fmt.format(v=value) if math.isfinite(value) else 'not defined'}, "
            + (f"{short:.3g}{unit} {side} the limit of {limit:g}{unit}." if math.isfinite(value)
               else "more failed samples than the quantile allows."))


def _inputs(ds: xr.Dataset) -> list[str]:
    st = json.loads(ds.attrs["study_settings"])
    lines = ["## Inputs", "",
             f"- soil: {ds.attrs['soil']}", f"- drill: {ds.attrs['drill']}",
             f"- g = {st['gravity']:g} m/s^2, target depth H = {st['depth']:g} m, friction "
             f"{st['friction']}",
             f"- uncertainty: {ds.attrs['draws_source']}",
             f"- uncertain inputs: {ds.attrs['parameters']}",
             f"- target: zeta >= {float(ds.attrs['zeta_min']):g} with probability "
             f"{float(ds.attrs['probability']):g} (by the interval's lower bound)",
             "- limits: " + _limit(ds, "torque_max", "torque 95 % quantile", "N m")
             + "; " + _limit(ds, "time_max", "drilling time", "min"),
             f"- grid: {ds.sizes['rpm']} rotation rates {float(ds.rpm.min()):g}-"
             f"{float(ds.rpm.max()):g} rpm x {ds.sizes['speed']} speeds "
             f"{float(ds.speed.min()):g}-{float(ds.speed.max()):g} mm/min, "
             f"{ds.sizes['sample']} draws per point ({ds.attrs['common_random_numbers']})"]
    return lines + [""]


def _limit(ds: xr.Dataset, key: str, what: str, unit: str) -> str:
    value = ds.attrs[key]
    return f"{what} none" if value == "none" else f"{what} <= {float(value):g} {unit}"


def _tradeoff_table(ds: xr.Dataset) -> list[str]:
    p = float(ds.attrs["probability"])
    lines = ["## Trade-off: zeta reached with probability "
             f"{p:g} against the drilling time", "",
             "Per speed, the largest zeta at the "
             f"{round(1 - p, 12):g} quantile over the rotation rates within the torque limit.",
             "", "| v [mm/min] | H / v [min] | zeta | at rpm |", "|---|---|---|---|"]
    for v in ds.speed.values:
        row = ds.sel(speed=v)
        z, r = float(row.tradeoff_zeta), float(row.tradeoff_rpm)
        lines.append(f"| {float(v):g} | {float(row.tradeoff_time):.3g} | "
                     + (f"{z:.3f} | {r:g} |" if math.isfinite(z) else
                        "none (no rpm within the torque limit, or the quantile is among the "
                        "failed samples) | - |"))
    return lines + [""]


def _failures(ds: xr.Dataset, s: dict[str, Any]) -> list[str]:
    n_all = int(ds.attrs["n_evaluations"])
    if int(ds.n_failed.max()) == 0:
        return ["## Failed solves", "", f"- none: all {n_all} solves ended with status ok.",
                ""]
    counts = ", ".join(f"{k} {v}" for k, v in s.get("status_counts", {}).items())
    stacked = ds.n_failed.stack(pt=("rpm", "speed"))
    worst = stacked.isel(pt=int(np.argmax(stacked.values)))
    line = (f"- statuses over all {n_all} solves: {counts}; failed samples are "
            f"{ds.attrs['failed_samples']}. Most failed samples at one point: "
            f"{int(worst)} of {ds.sizes['sample']} ({float(worst.rpm):g} rpm, "
            f"{float(worst.speed):g} mm/min).")
    return ["## Failed solves", "", line, ""]


def _next_measurement(ds: xr.Dataset, s: dict[str, Any]) -> list[str]:
    """The ranking of the candidate test gammas (only when the study asked for one)."""
    if "test_gamma" not in ds.dims:
        return []
    lines = ["## What to measure next", ""]
    ranking = s.get("next_measurement", {}).get("ranking", [])
    if not ranking:
        return lines + [f"- {ds.attrs['preposterior']}.", ""]
    best = ds.sel(test_gamma=ranking[0])
    lines += [f"One more calibration point at gamma {float(best.test_gamma):g} is worth the "
              "most: it is expected to narrow the spread (standard deviation) of zeta at the "
              f"recommended point from {float(ds.zeta_sd_recommended):.3g} to "
              f"{float(best.preposterior_sd):.3g} ({ds.attrs['preposterior']}).", "",
              "| test gamma | expected sd of zeta | effective sample size |", "|---|---|---|"]
    for g in ranking:
        row = ds.sel(test_gamma=g)
        lines.append(f"| {float(row.test_gamma):g} | {float(row.preposterior_sd):.3g} | "
                     f"{float(row.preposterior_ess):.0f} |")
    return lines + [""]


def plan_report(ds: xr.Dataset, s: dict[str, Any]) -> str:
    """The markdown report of a plan study.

    Parameters
    ----------
    ds : xarray.Dataset
        The plan's dataset (``NAME.nc``).
    s : dict
        Its summary (``summary.json``).

    Returns
    -------
    str
        The report: the recommendation in one sentence, the binding constraint, the
        inputs, the trade-off table, the failed solves, the method and the figures.
    """
    title = ds.attrs.get("title", ds.attrs.get("study_name", "plan"))
    first = recommendation_sentence(ds, s)
    lines = [f"# {title}", "", first[0].upper() + first[1:] + ("." if s.get("recommended")
                                                             else ""), ""]
    if s.get("recommended"):
        lines += ["What limits it: " + binding_sentence(ds, s), ""]
    lines += _inputs(ds) + _tradeoff_table(ds) + _next_measurement(ds, s) + _failures(ds, s)
    lines += ["## Method", "",
              "- P(zeta >= zeta_min) = k / N over the draws, with an interval per point: "
              f"{ds.attrs['interval']}; the recommendation is the point with the shortest "
              "drilling time whose lower bound reaches the probability and whose torque "
              "quantile and time are within the limits (ties: larger lower bound, smaller "
              "torque, smaller rpm).",
              f"- {int(ds.attrs['n_evaluations'])} solves of the batch solver "
              "(torque at the target depth from each solve's end state).",
              "- The interval is per point: it does not account for having chosen the "
              "point among the grid's.", ""]
    lines += figures_section(s.get("figures", []))
    return "\n".join(lines)



def findings(s: dict[str, Any]) -> list[str]:
    """A plan's recommended drive (or why there is none), from its summary."""
    r, b = s.get("recommended"), s.get("binding") or {}
    target = f"P(zeta >= {s.get('zeta_min')}) >= {s.get('probability')}"
    if not r:
        return [f"- no drive on the grid reaches {target} within the limits; binding: "
                f"{b.get('constraint', '?')} (see the report)"]
    return [f"- drill at {r['rpm']:g} rpm and {r['speed']:g} mm/min for {target}: "
            f"P = {_fmt(r['p_success'], '.3f')} (95 % lower bound "
            f"{_fmt(r['p_success_lower'], '.3f')}), torque 95 % quantile "
            f"{_fmt(r['torque_q95'], '.3g')} N m, {_fmt(r['drill_time'], '.3g')} min; what "
            f"limits it: {b.get('constraint', '?')}"]


render = plan_report
