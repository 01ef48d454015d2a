"""``report.md`` of a ``uq`` study: findings first, then the priors, then the tables.

Every number is read from the study's dataset at the labels it is printed under
(:class:`~auger_uq.outputs.table.Table`); an index the dataset flags is printed as flagged,
with its reason, and never ranked. A study of several soils gets one report that compares
them side by side, then one section per soil.
"""

from __future__ import annotations

import csv
import io
import json
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq._base.atomic import write_text_atomic
from auger_uq.outputs.files import soil_part
from auger_uq.outputs.report import StudyHeader, figures_section, scene_lines
from auger_uq.outputs.table import Table, estimate_text, flag_reason, index_cell, number_text
from auger_uq.scenario.scene import soil_title
from auger_uq.uq.indices import INDEX_NAMES

QUANTILE_LEVELS = (0.05, 0.5, 0.95)
"""The band quantiles a report prints [-]."""

STEADY_TOL = 0.01
"""|zeta - zeta_s| [-] above which the steady line is said to have left the transient."""

DEFAULT_PRIOR_RULES = {
    "mu_s": "default: tan of the repose angle ± 1 deg",
    "mu_0": "default: ± 5 % of the nominal value",
    "eta": "default: 0.5x-1.5x of the nominal value",
    "I_0": "default: between the paper's formula 0.206/sqrt(psi cos beta) and the quoted value",
    "noise": "the study's [noise] table",
}
"""Where a default prior comes from (``auger_uq.scenario.priors``), per input."""


def _direct(ds: xr.Dataset) -> xr.Dataset:
    return ds.sel(uq_method="sobol")


def _model_params(ds: xr.Dataset) -> list[str]:
    return [str(p) for p in ds.parameter.values if str(p) != "noise"]


def _gamma_rows(ds: xr.Dataset) -> list[tuple[float, str]]:
    return [(float(g), f"{g:.3g}") for g in ds.gamma.values]


def noise_sigma(ds: xr.Dataset) -> float | None:
    """The noise's sigma [-] the dataset records, None without noise."""
    if True not in ds.with_noise.values:
        return None
    return float(json.loads(str(ds.attrs.get("noise_model", "{}"))).get("sigma", np.nan))


def _noise_words(ds: xr.Dataset) -> str:
    model = json.loads(str(ds.attrs.get("noise_model", "{}")))
    sigma = float(model.get("sigma", np.nan))
    form = model.get("form", "multiplicative")
    return (f"the {100 * sigma:g} % multiplicative measurement noise" if form == "multiplicative"
            else f"the additive measurement noise of sd {sigma:g}")


def ranking(ds: xr.Dataset, gamma: float, with_noise: bool = False) -> str:
    """Inputs by decreasing Shapley effect at ``gamma`` (``>`` resolved, ``~`` intervals
    overlap); flagged effects are not ranked but named after the ranking."""
    at = _direct(ds).sel(gamma=gamma, with_noise=with_noise)
    names = [str(p) for p in ds.parameter.values if with_noise or str(p) != "noise"]
    value = {p: float(at.shapley.sel(parameter=p)) for p in names}
    half = {p: float(at.shapley_conf.sel(parameter=p)) for p in names}
    flagged = [p for p in names if bool(at.shapley_unreliable.sel(parameter=p))]
    ranked = sorted((p for p in names if p not in flagged), key=lambda p: -value[p])
    if not ranked:
        return "not computed (every Shapley effect is flagged)"
    text = ranked[0]
    for prev, cur in zip(ranked[:-1], ranked[1:], strict=True):
        tie = abs(value[prev] - value[cur]) <= half[prev] + half[cur]
        text += (" ~ " if tie else " > ") + cur
    small = [p for p in flagged if flag_reason(value[p], half[p]) == "not distinguishable from 0"]
    other = [p for p in flagged if p not in small]
    if small:
        text += "; " + ", ".join(small) + " ~0"
    if other:
        text += "; " + ", ".join(other) + " unreliable"
    return text


def _top_driver(ds: xr.Dataset, gamma: float) -> str | None:
    at = _direct(ds).sel(gamma=gamma, with_noise=False)
    ok = [p for p in _model_params(ds) if not bool(at.shapley_unreliable.sel(parameter=p))]
    return max(ok, key=lambda p: float(at.shapley.sel(parameter=p))) if ok else None


def steady_departure(ds: xr.Dataset) -> tuple[float | None, float | None]:
    """At the nominal inputs: the smallest grid gamma where |zeta - zeta_s| > STEADY_TOL
    (None: nowhere on the grid), and the gamma where the steady line crosses 0 (eq. (5.14) is
    a line through (1, 1); None if it does not fall)."""
    g = ds.gamma.values
    gap = np.abs(ds.zeta_nominal.values - ds.zeta_steady_nominal.values)
    over = np.flatnonzero(gap > STEADY_TOL)
    first = float(g[over[0]]) if over.size else None
    zs = ds.zeta_steady_nominal.values
    slope = (1.0 - zs) / (g - 1.0)
    k = float(np.nanmedian(slope)) if np.isfinite(slope).any() else np.nan
    zero = 1.0 + 1.0 / k if np.isfinite(k) and k > 0 else None
    return first, zero


def findings(ds: xr.Dataset) -> list[str]:
    """Plain-language findings of one soil's uq dataset, every number read from it."""
    out = []
    rows = _gamma_rows(ds)
    runs: list[tuple[str | None, list[float]]] = []
    for g, _ in rows:
        top = _top_driver(ds, g)
        if runs and runs[-1][0] == top:
            runs[-1][1].append(g)
        else:
            runs.append((top, [g]))
    direct = _direct(ds).sel(with_noise=False)
    parts = []
    for top, gs in runs:
        where = f"gamma {gs[0]:.3g}" + (f"-{gs[-1]:.3g}" if len(gs) > 1 else "")
        if top is None:
            parts.append(f"at {where} no Shapley effect is resolved")
            continue
        sh = [float(direct.shapley.sel(gamma=g, parameter=top)) for g in gs]
        share = f"{min(sh):.2f}" + (f"-{max(sh):.2f}" if len(gs) > 1 and
                                    f"{min(sh):.2f}" != f"{max(sh):.2f}" else "")
        parts.append(f"{top} at {where} (Shapley effect {share})")
    out.append("What drives zeta most (largest Shapley effect, model only): "
               + "; ".join(parts) + ".")
    q = direct.zeta_quantile
    g0, g1 = rows[0][0], rows[-1][0]
    band = [f"[{float(q.sel(gamma=g, quantile=0.05)):.3f}, "
            f"{float(q.sel(gamma=g, quantile=0.95)):.3f}] at gamma {g:.3g}"
            for g in dict.fromkeys((g0, g1))]
    out.append("zeta lies in its 90 % band (model uncertainty alone) " + " and ".join(band)
               + ".")
    sigma = noise_sigma(ds)
    if sigma is not None:
        qn = _direct(ds).sel(with_noise=True).zeta_quantile
        out.append(f"With {_noise_words(ds)} a single measurement lies in "
                   + " and ".join(f"[{float(qn.sel(gamma=g, quantile=0.05)):.3f}, "
                                  f"{float(qn.sel(gamma=g, quantile=0.95)):.3f}] at gamma "
                                  f"{g:.3g}" for g in dict.fromkeys((g0, g1))) + ".")
    excluded = float(ds.excluded_fraction[0])
    if excluded > 0:
        out.append(f"{100 * excluded:.1f} % of the prior box lies outside the model's domain "
                   "(no steady state, or zeta > 1); every result is conditioned on the domain.")
    first, zero = steady_departure(ds)
    steady = (f"At the nominal inputs the steady line zeta_s leaves the transient zeta by more "
              f"than {STEADY_TOL:g} from gamma {first:.3g} on (first such grid point)"
              if first is not None else
              f"At the nominal inputs the steady line zeta_s stays within {STEADY_TOL:g} of "
              f"the transient zeta on the whole grid (gamma {g0:.3g}-{g1:.3g})")
    steady += (f"; zeta_s turns negative at gamma {zero:.3g}." if zero is not None
               else ".")
    out.append(steady)
    return out


def one_line_finding(ds: xr.Dataset) -> str:
    """The first finding, for an index of studies."""
    return findings(ds)[0]


_DIST = re.compile(r"^(\w+)\((.*)\)$")


def _distribution_words(text: str, units: str) -> tuple[str, str]:
    """(kind in words, support) of a distribution's repr, e.g. ``Uniform(lower=1, upper=2)``."""
    m = _DIST.match(text)
    if not m:
        return text, ""
    kind, args = m.group(1), dict(kv.split("=", 1) for kv in m.group(2).split(", ") if "=" in kv)
    num = {k: float(v) for k, v in args.items()}
    u = "" if units in ("1", "") else f" {units}"
    if kind == "TanUniform":
        lo, hi = num["lower_deg"], num["upper_deg"]
        return (f"tan(phi), phi uniform on {lo:g}-{hi:g} deg",
                f"{np.tan(np.radians(lo)):.4g} to {np.tan(np.radians(hi)):.4g}")
    if kind in ("Uniform", "LogUniform"):
        words = "uniform" if kind == "Uniform" else "log-uniform"
        return words, f"{num['lower']:.4g} to {num['upper']:.4g}{u}"
    if kind == "Normal":
        return f"normal, mean {num['mu']:g}, sd {num['sigma']:g}", "unbounded"
    return text, ""


def prior_table(ds: xr.Dataset) -> list[str]:
    """Input, distribution, support, nominal value and where the prior comes from."""
    try:
        user = set(tomllib.loads(str(ds.attrs.get("study_text", ""))).get("priors", {}))
    except tomllib.TOMLDecodeError:
        user = set()
    names = [str(p) for p in ds.parameter.values]

    def cell(p: Any, col: Any) -> str:
        units = str(ds.parameter_units.sel(parameter=p).values)
        words, support = _distribution_words(
            str(ds.parameter_distribution.sel(parameter=p).values), units)
        if col == "distribution":
            if p == "noise":
                sigma = noise_sigma(ds)
                return (f"{words}: zeta_obs = zeta (1 + {sigma:g} e)" if
                        "multiplicative" in str(ds.attrs.get("noise_model")) else
                        f"{words}: zeta_obs = zeta + {sigma:g} e")
            return words
        if col == "support":
            return support
        if col == "nominal":
            return "-" if p == "noise" else f"{float(ds.parameter_nominal.sel(parameter=p)):.4g}"
        return (f"user: [priors.{p}]" if p in user
                else DEFAULT_PRIOR_RULES.get(str(p), "default"))

    table = Table("input", [(p, f"{p} [{ds.parameter_units.sel(parameter=p).values}]")
                            for p in names],
                  [(c, c) for c in ("distribution", "support", "nominal", "source")], cell)
    return ["## Priors", "", *table.markdown(), ""]


def _shapley_section(ds: xr.Dataset, h: str) -> list[str]:
    direct = _direct(ds)
    params = _model_params(ds)
    s1_sum = direct.S1.sel(with_noise=False, parameter=params).sum("parameter")
    s1_flag = direct.S1_unreliable.sel(with_noise=False, parameter=params).any("parameter")

    def cell(g: Any, p: Any) -> str:
        if p == "ranking":
            return ranking(ds, g)
        if p == "interaction":
            if bool(s1_flag.sel(gamma=g)):
                return "n/a (an S1 is flagged)"
            return f"{1.0 - float(s1_sum.sel(gamma=g)):.2f}"
        return index_cell(direct, "shapley", with_noise=False, gamma=g, parameter=p)

    table = Table("gamma", _gamma_rows(ds),
                  [("ranking", "ranking"), *((p, p) for p in params),
                   ("interaction", "1 - sum S1")], cell)
    negative = bool(((1.0 - s1_sum) < 0).any())
    note = (" 1 - sum S1 is negative at some gamma: with inputs made dependent by the domain, "
            "the full first-order indices overlap." if negative else "")
    return [f"{h} What drives zeta (Shapley effects, model only)", "",
            "Ranking per gamma (`~`: the 95 % intervals overlap, a tie; `~0`: the interval "
            "covers 0). The Shapley effects share the variance of zeta among the inputs and "
            "sum to 1." + note, "", *table.markdown(), ""]


def _s1_st_section(ds: xr.Dataset, h: str) -> list[str]:
    direct = _direct(ds)
    params = _model_params(ds)
    cols = [((i, p), f"{i} {p}") for i in ("S1", "ST") for p in params]
    table = Table("gamma", _gamma_rows(ds), cols, lambda g, c: index_cell(
        direct, c[0], with_noise=False, gamma=g, parameter=c[1]))
    return [f"{h} Full first-order and independent total indices (model only)", "",
            *table.markdown(), ""]


def _noise_section(ds: xr.Dataset, h: str) -> list[str]:
    if noise_sigma(ds) is None:
        return []
    direct = _direct(ds)
    table = Table("gamma", _gamma_rows(ds), [("ranking", "ranking"),
                                             ("noise", "Shapley of the noise")],
                  lambda g, c: ranking(ds, g, with_noise=True) if c == "ranking" else
                  index_cell(direct, "shapley", with_noise=True, gamma=g, parameter="noise"))
    return [f"{h} A measurement: zeta_obs with {_noise_words(ds)}", "", *table.markdown(), ""]


def _bands_section(ds: xr.Dataset, h: str) -> list[str]:
    direct = _direct(ds)
    noises = [bool(w) for w in ds.with_noise.values]
    cols: list[tuple[Any, str]] = [(("mean", False), "mean")]
    for w in noises:
        who = "measurement" if w else "model"
        cols += [((q, w), f"{who} {100 * q:g} %") for q in QUANTILE_LEVELS]

    def cell(g: Any, c: Any) -> str:
        what, w = c
        if what == "mean":
            return number_text(float(direct.zeta_mean.sel(gamma=g, with_noise=False)))
        return number_text(float(direct.zeta_quantile.sel(gamma=g, with_noise=w,
                                                          quantile=what)))

    return [f"{h} Bands on zeta(gamma)", "",
            "Mean and 5 / 50 / 95 % quantiles of zeta over the prior conditioned on the domain "
            "(model: the model's uncertainty alone; measurement: with the noise), from the "
            "direct sample of the model.", "",
            *Table("gamma", _gamma_rows(ds), cols, cell).markdown(), ""]


COORDINATES_SENTENCE: dict[str, str] = {
    "steady_slope": (" It is fitted in the coordinates (mu_s, s, eta, I_0), mu_0 replaced by "
                     "the steady line's slope s = (1 - zeta_s)/(gamma - 1), in which zeta is "
                     "smooth up to the domain's edge ([pce] coordinates = \"steady_slope\")."),
}
"""What the report says of a surrogate fitted in other coordinates than the inputs."""


def _coordinates_sentence(ds: xr.Dataset) -> str:
    """The sentence on the surrogate's coordinates (none for the inputs themselves)."""
    return COORDINATES_SENTENCE.get(str(ds.attrs.get("pce_coordinates", "inputs")), "")


def _cross_check_section(ds: xr.Dataset, h: str) -> list[str]:
    loo = ds.pce_loo_error.sel(with_noise=False)
    limit = float(ds.attrs["max_loo_error"])
    flagged = [g for g, _ in _gamma_rows(ds) if not float(loo.sel(gamma=g)) <= limit]
    dis = ds.methods_disagree.any(("with_noise", "parameter"))
    bad = [g for g, _ in _gamma_rows(ds) if bool(dis.sel(gamma=g)) and g not in flagged]
    table = Table("gamma", _gamma_rows(ds), [("deg", "PCE degree"), ("loo", "PCE LOO error")],
                  lambda g, c: (str(int(ds.pce_degree.sel(with_noise=False, gamma=g)))
                                if c == "deg" else f"{float(loo.sel(gamma=g)):.2g}"))
    lines = [f"{h} Direct against surrogate", "",
             "The polynomial-chaos surrogate (PCE) is fitted on the same target; its indices "
             "are a cross-check, and it serves as a control variate of the direct estimator "
             f"(unbiased whatever its error). Its validation error limit is {limit:g}."
             + _coordinates_sentence(ds), "",
             *table.markdown(), "",
             "PCE flagged (error above the limit; its indices are not results there): "
             + (", ".join(f"gamma {g:.3g}" for g in flagged) or "none") + ".",
             "Direct and surrogate indices differ beyond their joint interval + 0.01 at an "
             "unflagged gamma: " + (", ".join(f"{g:.3g}" for g in bad) or "none") + "."]
    return lines + [""]


def _solves_per_gamma(ds: xr.Dataset, n_base: int | None) -> dict[float, int] | None:
    """Model solves of the direct estimator per gamma: replicates x base samples x 2^k rows
    (the all-subset design of the k model inputs); None where that does not add up to the
    dataset's count."""
    if n_base is None:
        return None
    k = len(_model_params(ds))
    per = {g: int(ds.sobol_replicates.sel(gamma=g)) * int(n_base) * (1 << k)
           for g, _ in _gamma_rows(ds)}
    return per if sum(per.values()) == int(ds.n_solves.sel(uq_method="sobol")) else None


def _largest_half_width(ds: xr.Dataset) -> xr.DataArray:
    """The direct estimator's largest half-width of any index, input and output, per gamma."""
    direct = _direct(ds)
    half = xr.concat([direct[f"{idx}_conf"] for idx in INDEX_NAMES], "index")
    return half.max(("index", "with_noise", "parameter"))


def _target_unmet(largest: xr.DataArray, target: float | None) -> list[float]:
    """The gammas whose largest half-width (:func:`_largest_half_width`) is above
    ``[sobol] target_half_width`` (none without a target)."""
    if not target:
        return []
    return [float(g) for g, hw in zip(largest.gamma.values, largest.values, strict=True)
            if not hw <= target]


def _cost_section(ds: xr.Dataset, h: str) -> list[str]:
    settings = json.loads(str(ds.attrs.get("index_settings", "{}")))
    n_base = settings.get("n_base")
    target = settings.get("target_half_width")
    per = _solves_per_gamma(ds, n_base)
    points = "pce_points" in ds
    largest = _largest_half_width(ds)
    unmet = _target_unmet(largest, target)

    def cell(g: Any, c: Any) -> str:
        if c == "rep":
            return str(int(ds.sobol_replicates.sel(gamma=g)))
        if c == "solves":
            return "n/a" if per is None else str(per[g])
        if c == "pce":
            return str(int(ds.pce_points.sel(gamma=g)))
        return f"{float(largest.sel(gamma=g)):.2g}"

    cols = [("rep", "replicates"), *([("solves", "direct solves")] if per else []),
            *([("pce", "PCE points")] if points else []), ("hw", "largest half-width")]
    pce_settings = json.loads(str(ds.attrs.get("pce_settings", "{}")))
    grows = points and pce_settings.get("max_samples") and target
    solves = {str(m): int(v) for m, v in zip(ds.uq_method.values, ds.n_solves.values,
                                             strict=True)}
    return [f"{h} Cost", "",
            f"{n_base} base samples per replicate"
            + (f"; replicates are added per gamma until every half-width is at most {target:g}"
               if target else "")
            + (f", and the PCE design ({pce_settings.get('n_samples')} points to start) is "
               "doubled first where the replicates still needed would cost more solves, up to "
               f"{pce_settings.get('max_samples')} points" if grows else "")
            + f". Model solves: {solves['sobol']} (direct), {solves['pce']} (PCE design).", "",
            *Table("gamma", _gamma_rows(ds), cols, cell).markdown(), "",
            *([_unmet_line(ds, target, unmet, settings.get("max_replicates")), ""]
              if unmet else [])]


def _unmet_line(ds: xr.Dataset, target: float, unmet: list[float], cap: Any) -> str:
    """The sentence that names each gamma whose largest half-width is above the target."""
    capped = [g for g in unmet if int(ds.sobol_replicates.sel(gamma=g)) == cap]
    where = ", ".join(f"{g:.3g}" for g in unmet)
    if capped == unmet:
        why = f": the replicates stopped at the {cap} allowed ([sobol] max_replicates)"
    elif capped:
        why = (f" (at gamma {', '.join(f'{g:.3g}' for g in capped)} the replicates stopped "
               f"at the {cap} allowed, [sobol] max_replicates)")
    else:
        why = ""
    return (f"Target {target:g} not met at gamma {where}{why}; the half-widths there are "
            "as printed, wider than asked.")


def _domain_section(ds: xr.Dataset, h: str) -> list[str]:
    excluded = float(ds.excluded_fraction[0])
    half = float(ds.excluded_fraction_conf[0])
    failed = {str(m): int(ds.n_failed.sel(uq_method=m).sum()) for m in ds.uq_method.values}
    n_box = ds.sizes.get("box_draw", 0)
    if excluded > 0:
        validity = ds.validity_ST.isel(gamma=0)
        pushers = sorted(_model_params(ds), key=lambda p: -float(validity.sel(parameter=p)))
        lines = [f"Prior mass of the box outside the model's domain: "
                 f"{estimate_text(excluded, half)} (no steady root, or a rising steady line: "
                 "zeta > 1). The prior is conditioned on the domain (docs/model.md).",
                 "Which inputs push a sample out (total index of the domain indicator over the "
                 "box): " + ", ".join(f"{p} {float(validity.sel(parameter=p)):.2f}"
                                       for p in pushers) + "."]
    else:
        lines = ["No draw of the prior box fell outside the model's domain "
                 f"({n_box} draws in the map; the excluded mass is at most {half:.2g} at 95 %)."]
    lines.append(f"Failed solves inside the domain: {failed.get('sobol', 0)} design rows "
                 f"dropped (direct), {failed.get('pce', 0)} (PCE design).")
    return [f"{h} The model's domain", "", *lines, ""]


def _details(ds: xr.Dataset, h: str) -> list[str]:
    return [*_domain_section(ds, h), *_shapley_section(ds, h), *_s1_st_section(ds, h),
            *_noise_section(ds, h), *_bands_section(ds, h), *_cross_check_section(ds, h),
            *_cost_section(ds, h)]


def _header(ds: xr.Dataset, soils: list[str] | None = None) -> list[str]:
    head = StudyHeader.of(ds.attrs)
    model = head.model_line()
    seed = head.seed
    if soils:  # a study of several soils: its own seed (each soil's is drawn from it)
        model = model.replace(f"soil {head.settings['soil']}", "soils " + ", ".join(soils), 1)
        try:
            seed = int(tomllib.loads(str(ds.attrs.get("study_text", "")))["study"]["seed"])
        except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError):
            pass
    truncated = float(ds.excluded_fraction[0]) > 0
    target = ("the prior conditioned on the model's domain (the inputs are then dependent)"
              if truncated else "the prior (no draw of it fell outside the model's domain)")
    replicate = ("batches of the rejection sampler" if truncated
                 else "scramblings of the Sobol' design")
    return [f"Study `{head.name}` (kind `uq`), {model}, seed {seed}. Every number is an "
            f"estimate over {target}; intervals are {100 * _conf_level(ds):g} % Student-t "
            f"intervals over independent replicates ({replicate}).", ""]


def _conf_level(ds: xr.Dataset) -> float:
    return float(json.loads(str(ds.attrs.get("index_settings", "{}"))).get("conf_level", 0.95))


def uq_report(ds: xr.Dataset, s: dict[str, Any], figures: list[str] | None = None) -> str:
    """Markdown report of a uq study of one soil, from its dataset (``s``: its summary,
    for the figure list)."""
    head = StudyHeader.of(ds.attrs)
    lines = [f"# {head.title}", "", "## Findings", "", *findings(ds), "", *_header(ds),
             *scene_lines(ds), *prior_table(ds), *_details(ds, "##"),
             *figures_section(s.get("figures", []) if figures is None else figures)]
    return "\n".join(lines)


def uq_soils_report(parts: dict[str, xr.Dataset], s: dict[str, Any],
                    figures: dict[str, list[str]]) -> str:
    """One report of a uq study over several soils: the soils side by side, then each."""
    first = next(iter(parts.values()))
    head = StudyHeader.of(first.attrs)
    lines = [f"# {head.title}", "", "## Findings", ""]
    for soil, ds in parts.items():
        lines += [f"**{soil_title(soil)}.** " + " ".join(findings(ds)), ""]
    lines += _header(first, list(parts)) + _side_by_side(parts)
    for soil, ds in parts.items():
        lines += [f"## {soil_title(soil)}", "", *scene_lines(ds)]
        lines += [line.replace("## ", "### ", 1) if line.startswith("## ") else line
                  for line in prior_table(ds)]
        lines += _details(ds, "###")
        lines += [line.replace("## ", "### ", 1) if line.startswith("## ") else line
                  for line in figures_section(figures.get(soil, []))]
    return "\n".join(lines)


def _side_by_side(parts: dict[str, xr.Dataset]) -> list[str]:
    """gamma against soil: the ranking and the model's 90 % band."""
    grids = [tuple(float(g) for g in ds.gamma.values) for ds in parts.values()]
    if len(set(grids)) != 1:
        return []
    rows = _gamma_rows(next(iter(parts.values())))
    cols = [((soil, what), f"{soil_title(soil)} {what}") for soil in parts
            for what in ("ranking", "5-95 %")]

    def cell(g: Any, c: Any) -> str:
        soil, what = c
        ds = parts[soil]
        if what == "ranking":
            return ranking(ds, g)
        q = _direct(ds).sel(with_noise=False, gamma=g).zeta_quantile
        return f"{float(q.sel(quantile=0.05)):.3f}-{float(q.sel(quantile=0.95)):.3f}"

    return ["## The soils side by side", "",
            "What drives zeta (Shapley ranking, model only) and its 90 % band.", "",
            *Table("gamma", rows, cols, cell).markdown(), ""]


def _summary_numbers(ds: xr.Dataset) -> dict[str, Any]:
    """The numbers of a UQ dataset a reader needs (all read from the dataset).

    Per gamma: every index with its half-width, the interaction share, the noise's
    share, the 90 % band widths; plus the domain, the cross-check and the cost (the
    rankings are added by :func:`summarize`).
    """
    gamma = ds.gamma.values
    params = [str(p) for p in ds.parameter.values]
    model_params = [p for p in params if p != "noise"]
    direct = ds.sel(uq_method="sobol")
    out: dict[str, Any] = {"gamma": [float(g) for g in gamma], "target": ds.attrs.get("target"),
                           "interval": ds.attrs.get("interval")}
    for noise in ds.with_noise.values:
        sub = direct.sel(with_noise=noise)
        key = "with_noise" if noise else "model_only"
        names = params if noise else model_params
        out[key] = {  # the rankings: uq_report.summarize, which knows the flags
            **{f"{idx}{suffix}": {p: [round(float(v), 4) for v in
                                      sub[f"{idx}{suffix}"].sel(parameter=p).values]
                                  for p in names}
               for idx in INDEX_NAMES for suffix in ("", "_conf")},
            "interaction_share": [round(1.0 - float(v), 4) for v in
                                  sub.S1.sel(parameter=names).sum("parameter").values],
        }
    if True in ds.with_noise.values and "noise" in params:
        out["noise_shapley_by_gamma"] = out["with_noise"]["shapley"]["noise"]
    q = direct.zeta_quantile
    out["band_width_90"] = {("prediction" if noise else "confidence"): [
        round(float(v), 4) for v in (q.sel(with_noise=noise, quantile=0.95)
                                     - q.sel(with_noise=noise, quantile=0.05)).values]
        for noise in ds.with_noise.values}
    out["zeta_mean"] = [round(float(v), 4) for v in
                        direct.zeta_mean.sel(with_noise=False).values]
    out["pce_loo_error"] = [float(f"{v:.3g}") for v in
                            ds.pce_loo_error.sel(with_noise=False).values]
    out["pce_degree"] = [int(v) for v in ds.pce_degree.sel(with_noise=False).values]
    dis = ds.methods_disagree.any(("with_noise", "parameter")).values
    out["methods_disagree_gamma"] = [float(g) for g, d in zip(gamma, dis, strict=True) if d]
    loo_bad = ~(ds.pce_loo_error.values <= float(ds.attrs["max_loo_error"])).all(axis=0)
    out["pce_flagged_gamma"] = [float(g) for g, b in zip(gamma, loo_bad, strict=True) if b]
    out["methods_disagree_unflagged_gamma"] = [g for g in out["methods_disagree_gamma"]
                                               if g not in out["pce_flagged_gamma"]]
    out["methods_disagree_detail"] = _disagreements(ds, out["methods_disagree_unflagged_gamma"])
    out["control_variate"] = [bool(v) for v in ds.control_variate.values]
    largest = _largest_half_width(ds)
    out["half_width_max"] = float(largest.max())
    out["half_width_max_by_gamma"] = [round(float(v), 4) for v in largest.values]
    out["replicates"] = [int(v) for v in ds.sobol_replicates.values]
    settings = json.loads(ds.attrs.get("index_settings", "{}"))
    out["target_unmet_gamma"] = _target_unmet(largest, settings.get("target_half_width"))
    out["n_base"] = settings.get("n_base")
    out["target_half_width"] = settings.get("target_half_width")
    out["n_evaluations"] = {str(m): int(v) for m, v in zip(ds.uq_method.values,
                                                           ds.n_evaluations.values, strict=True)}
    out["n_solves"] = {str(m): int(v) for m, v in zip(ds.uq_method.values,
                                                      ds.n_solves.values, strict=True)}
    out["n_failed"] = {str(m): int(ds.n_failed.sel(uq_method=m).sum())
                       for m in ds.uq_method.values}
    out["excluded_fraction"] = round(float(ds.excluded_fraction[0]), 4)
    out["excluded_fraction_conf"] = round(float(ds.excluded_fraction_conf[0]), 4)
    out["validity_ST"] = {p: round(float(ds.validity_ST.sel(parameter=p)[0]), 3)
                          for p in params}
    return out


def _disagreements(ds: xr.Dataset, gammas: list[float]) -> list[str]:
    """Each index where direct and surrogate differ beyond their joint interval + 0.01."""
    out = []
    for g in gammas:
        at = ds.sel(gamma=g)
        for noise in at.with_noise.values:
            row = at.sel(with_noise=noise)
            for k in INDEX_NAMES:
                for p in row.parameter.values:
                    d, s_ = (row[k].sel(uq_method=m, parameter=p) for m in ("sobol", "pce"))
                    hd, hs = (row[f"{k}_conf"].sel(uq_method=m, parameter=p)
                              for m in ("sobol", "pce"))
                    if abs(float(d - s_)) > float(np.hypot(hd, hs)) + 0.01:
                        out.append(f"gamma {g:.3g}{' (with noise)' if noise else ''}: {k} of "
                                   f"{p}, direct {float(d):.3f} +- {float(hd):.3f}, PCE "
                                   f"{float(s_):.3f} +- {float(hs):.3f}")
    return out


def summarize(ds: xr.Dataset) -> dict[str, Any]:
    """:func:`_summary_numbers` with rankings that leave flagged effects
    out (:func:`ranking`), the band quantiles and the one-line finding."""
    out = _summary_numbers(ds)
    gammas = [g for g, _ in _gamma_rows(ds)]
    for noise in ds.with_noise.values:
        key = "with_noise" if noise else "model_only"
        out[key]["ranking"] = [ranking(ds, g, with_noise=bool(noise)) for g in gammas]
    q = _direct(ds).zeta_quantile
    out["zeta_quantiles"] = {("measurement" if w else "model"): {
        f"{100 * lv:g}": [float(q.sel(with_noise=w, gamma=g, quantile=lv))  # unrounded: the
                          for g in gammas] for lv in QUANTILE_LEVELS}  # readers round once
        for w in ds.with_noise.values}
    out["finding"] = one_line_finding(ds)
    first, zero = steady_departure(ds)
    out["steady_departs_gamma"], out["steady_zero_gamma"] = first, zero
    return out


INDICES_CSV_HEADER = ("soil", "gamma", "output", "index", "parameter", "estimate",
                      "half_width", "reliable")
BANDS_CSV_HEADER = ("soil", "gamma", "output", "mean", "q05", "q50", "q95")


def tidy_rows(parts: dict[str, xr.Dataset]) -> tuple[list[tuple], list[tuple]]:
    """The rows of ``indices.csv`` and ``bands.csv`` (direct estimator), per soil label."""
    indices, bands = [], []
    for soil, ds in parts.items():
        direct = _direct(ds)
        for w in ds.with_noise.values:
            output = "zeta_obs" if w else "zeta"
            names = [str(p) for p in ds.parameter.values if w or str(p) != "noise"]
            for g, _ in _gamma_rows(ds):
                at = direct.sel(with_noise=w, gamma=g)
                for index in INDEX_NAMES:
                    for p in names:
                        value = float(at[index].sel(parameter=p))
                        half = float(at[f"{index}_conf"].sel(parameter=p))
                        ok = not bool(at[f"{index}_unreliable"].sel(parameter=p))
                        indices.append((soil, g, output, index, p, value, half, ok))
                q = at.zeta_quantile
                bands.append((soil, g, output, float(at.zeta_mean),
                              *(float(q.sel(quantile=lv)) for lv in QUANTILE_LEVELS)))
    return indices, bands


def _csv_text(comment: str, header: tuple[str, ...], rows: list[tuple]) -> str:
    buf = io.StringIO()
    buf.write(comment + "\n")
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([repr(x) if isinstance(x, float) else
                         ("true" if x is True else "false" if x is False else x) for x in row])
    return buf.getvalue()


def write_csvs(parts: dict[str, xr.Dataset], study_dir: Path) -> list[Path]:
    """``indices.csv`` and ``bands.csv`` of a uq study (tidy: one value a row) in
    ``study_dir``; returns their paths."""
    indices, bands = tidy_rows(parts)
    study_dir.mkdir(parents=True, exist_ok=True)
    return [
        write_text_atomic(study_dir / "indices.csv", _csv_text(
            "# Sensitivity indices of zeta [-] (output zeta: the model alone; zeta_obs: a "
            "measurement with the noise); gamma [-]; half_width: 95 % interval; reliable: "
            "false where the dataset flags the index (not to be quoted)",
            INDICES_CSV_HEADER, indices)),
        write_text_atomic(study_dir / "bands.csv", _csv_text(
            "# Mean and 5 / 50 / 95 % quantiles of zeta [-] over the prior conditioned on the "
            "model's domain (direct sample); gamma [-]", BANDS_CSV_HEADER, bands)),
    ]


def readme_findings(s: dict[str, Any]) -> list[str]:
    """The README lines of a uq study's summary (per soil with [model] soils)."""
    out: list[str] = []
    if "by_soil" in s:
        for soil, part in s["by_soil"].items():
            out.append(f"- **Soil-{soil}**")
            out += ["  " + line for line in readme_findings(part)]
    elif "model_only" not in s:
        out.append("- (summary written by an older auger_uq: rerun the study)")
    else:
        gamma = s["gamma"]
        out.append(f"- {s.get('finding', 'no finding recorded: rerun the study')}")
        out.append("- Shapley ranking (model only; `~`: a tie, `~0`: not resolved from 0):")
        for j in sorted({0, len(gamma) // 2, len(gamma) - 1}):
            out.append(f"  - gamma {gamma[j]:.3g}: {s['model_only']['ranking'][j]}")
        q = s.get("zeta_quantiles", {}).get("model")
        if q:
            out.append("- zeta, 5 / 50 / 95 % (model only): " + "; ".join(
                f"gamma {g:.3g}: {q['5'][j]:.3f} / {q['50'][j]:.3f} / {q['95'][j]:.3f}"
                for j, g in enumerate(gamma) if j in (0, len(gamma) - 1)))
        if s["excluded_fraction"] > 0:
            out.append(f"- prior mass outside the model's domain: "
                       f"{s['excluded_fraction']:.3f} ± {s['excluded_fraction_conf']:.3f}")
        out.append(f"- largest 95 % half-width of any index: {s['half_width_max']:.2g}")
        flagged = ", ".join(f"{g:.3g}" for g in s["pce_flagged_gamma"]) or "none"
        disagree = ", ".join(f"{g:.3g}" for g in s["methods_disagree_unflagged_gamma"]) or "none"
        out.append(f"- PCE flagged (LOO above threshold) at gamma: {flagged}; direct and "
                   f"surrogate disagree at an unflagged gamma: {disagree}")
    return out


def render(ds: xr.Dataset, summary: dict[str, Any]) -> str:
    """``report.md`` of a uq dataset (one section per soil with a ``soil`` dimension)."""
    if "soil" not in ds.dims:
        return uq_report(ds, summary)
    soils = [str(soil) for soil in ds.soil.values]
    return uq_soils_report(
        {soil: soil_part(ds, soil) for soil in soils}, summary,
        {soil: [f for f in summary["figures"] if f"_soil_{soil}." in f] for soil in soils})
