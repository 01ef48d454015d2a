"""``report.md`` of a calibration study, from its dataset's attributes and its summary.

It answers first: whether the sampler converged (the first line when it did not),
whether the model fits the data, whether a prior's bound holds a parameter, what
the data determine, and where known true values lie; then the inputs and details.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import xarray as xr

from auger_uq.calibration.checks import BOUND_MASS, BOUND_WIDTH, BoundHit, bound_sentence
from auger_uq.calibration.posterior import IDENTIFIED_RATIO, UNIDENTIFIED_RATIO
from auger_uq.outputs.report import StudyHeader, _fmt, figures_section


def _g(x: float, name: str = "") -> str:
    return f"{1e3 * x:.4g} mm" if name == "eta" else f"{x:.4g}"


def _not_converged_line(s: dict[str, Any]) -> str:
    r, t = s["stop_rule"], s["targets"]
    return (f"**Not converged**: after {s['n_steps']} steps (the [mcmc] max_steps budget) the "
            f"largest R-hat is {r['r_hat_max']:.4f} (target <= {t['r_hat_max']}) and the "
            f"smallest bulk ESS {r['ess_bulk_min']:.0f} (target >= {t['ess_bulk_min']:g}): "
            "every number below is provisional; raise [mcmc] max_steps.")


def _lines_of(points: list[dict[str, Any]]) -> str:
    return ", ".join(f"line {p['line']}" if p["line"] is not None else f"point {p['point']}"
                     for p in points)


def _fit_finding(s: dict[str, Any]) -> str:
    c, ppc = s["checks"], s["ppc"]
    n = len(ppc["points"])
    fam = f"{100 * ppc['family_level']:.4g} %"
    out = [p for p in ppc["points"] if p["outside_family"]]
    loose = [p for p in ppc["points"] if p["outside_99"] and not p["outside_family"]]
    p_text = (f"posterior predictive p-value of the chi-square discrepancy "
              f"{c['ppc_p_value']:.3g} (misfit below {ppc['alpha']:g})")

    def listed(points: list[dict[str, Any]]) -> str:
        return ", ".join(f"{_lines_of([p])}, gamma {p['gamma']:g}, PIT {p['pit']:.4f}"
                         for p in points)

    verb_l = "lies outside its" if len(loose) == 1 else "lie outside their"
    chance = (f" {len(loose)} of {n} points {verb_l} 99 % interval ({listed(loose)}); a "
              f"correct model puts {0.01 * n:.2g} of {n} points there on average."
              if loose else "")
    if not c["misfit"]:
        return (f"The model fits these data: {p_text}, and no point lies outside its "
                f"{fam} posterior predictive interval (99 % adjusted for the {n} points)."
                + chance)
    verb = "lies outside its" if len(out) == 1 else "lie outside their"
    where = (f"{len(out)} of {n} points {verb} {fam} predictive interval (99 % adjusted for "
             f"the {n} points: a correct model puts a point there in fewer than 1 % of data "
             f"sets) ({listed(out)})")
    if c["ppc_p_value"] < ppc["alpha"]:
        return (f"**The model does not fit these data** ({p_text}"
                + (f"; {where}" if out else "") + "). The posterior below is the best this "
                "model can do with them, not a measurement of the soil: check the data "
                "(units: zeta is a fraction; columns) and the model's assumptions.")
    return (f"**Misfit flagged at single points**: {where}, while the global test does not "
            f"reject ({p_text}). Check those measurements.")


def _identified_finding(s: dict[str, Any]) -> str:
    par = s["parameters"]
    single = [f"{n} (width ratio {p['width_ratio']:.2f})" for n, p in par.items()
              if p["identified"] == "identified"]
    combos = [f"{d['label']} (width {d['width_ratio']:.2f} of the prior's)"
              for d in s["directions"] if d["identified"] and d["n_terms"] >= 2]
    parts = []
    if single:
        parts.append("the data identify " + ", ".join(single))
    if combos:
        parts.append(("they" if single else "the data") + " determine the combination"
                     + ("s " if len(combos) > 1 else " ") + "; ".join(combos))
    if not parts:
        return ("The data narrow no parameter and no combination below half the prior's "
                "width.")
    text = "; ".join(parts)
    return text[0].upper() + text[1:] + "."


def _truth_finding(s: dict[str, Any]) -> str | None:
    truth = s.get("truth") or {}
    if not truth:
        return None
    out = [n for n, t in truth.items() if not t["inside_90"]]
    if not out:
        return (f"Every known true value ({', '.join(truth)}) lies inside its 90 % posterior "
                "interval.")
    return ("Known true value outside its 90 % posterior interval: " + ", ".join(
        f"{n} (at the {100 * truth[n]['quantile']:.1f} % point of its posterior)" for n in out)
        + ".")


def _findings(s: dict[str, Any]) -> list[str]:
    lines = ["## Findings", "", f"- {_fit_finding(s)}"]
    for h in s["prior_bounds"]:
        hit = BoundHit(h["name"], h["side"], h["bound"], h["mass"])
        lines.append(f"- {bound_sentence(hit, _g(hit.bound, hit.name))} "
                     f"({100 * hit.mass:.0f} % of its posterior within {100 * BOUND_WIDTH:g} % "
                     "of the prior's width of that end).")
    lines.append(f"- {_identified_finding(s)}")
    truth = _truth_finding(s)
    if truth:
        lines.append(f"- {truth}")
    return lines + [""]


def _inputs(attrs: Mapping[str, Any], s: dict[str, Any], head: StudyHeader) -> list[str]:
    m = head.settings
    soil = ("the [soil] table" if m["soil"] == "user" else f"the Soil-{m['soil']} preset")
    lines = [f"Study `{head.name}` (kind `calibration`, seed {head.seed}): posterior of "
             f"{', '.join(s['parameters'])} given {s['n_points']} measured zeta(gamma) "
             f"points from `{s['data_file']}` ({soil} for everything "
             f"else, {m['friction']} friction).", "",
             f"Soil: {attrs['soil']}.", f"Drill: {attrs['drill']}.", ""]
    noise = s["noise"]
    if noise["estimate"]:
        lines.append(f"Noise: {noise['form']}, sigma inferred (log-uniform prior on "
                     f"[{noise['sigma_min']:g}, {noise['sigma_max']:g}]); points with a "
                     "sigma column use theirs.")
    else:
        lines.append(f"Noise: {noise['form']}, sigma = {noise['sigma']:g}"
                     + (" (relative)" if noise["form"] == "multiplicative" else "")
                     + "; points with a sigma column use theirs.")
    return lines + [""]


def _convergence(s: dict[str, Any]) -> list[str]:
    t, r = s["targets"], s["stop_rule"]
    lines = ["## Convergence", ""]
    rule = (f"every R-hat <= {t['r_hat_max']} (largest {r['r_hat_max']:.4f}) and every bulk "
            f"ESS >= {t['ess_bulk_min']:g} (smallest {r['ess_bulk_min']:.0f}; tail ESS "
            f"smallest {r['ess_tail_min']:.0f})")
    if s["converged"]:
        lines.append(f"Converged after {s['n_steps']} steps of {s['walkers']} walkers "
                     f"({s['sampling_seconds']} s of sampling): {rule}, computed from the "
                     f"{r['draws']} draws of the second half of the run.")
    else:
        lines.append(f"Not converged: the step budget of {s['n_steps']} steps was reached "
                     f"({s['sampling_seconds']} s) with largest R-hat {r['r_hat_max']:.4f} "
                     f"(target <= {t['r_hat_max']}) and smallest bulk ESS "
                     f"{r['ess_bulk_min']:.0f} (target >= {t['ess_bulk_min']:g}), computed "
                     f"from the {r['draws']} draws of the second half of the run.")
    st = s["start"]
    lines += ["", f"Draws: {s['n_draws_run']} made ({s['n_steps']} steps x {s['walkers']} "
              f"walkers), {r['draws']} in the second half, **{s['n_posterior_draws']} stored** "
              "in the dataset (the second half thinned). Every quantile, correlation, check "
              "and the R-hat and ESS columns below are computed from the stored draws "
              f"(largest R-hat {s['r_hat_max']:.4f}, smallest bulk ESS "
              f"{s['ess_bulk_min']:.0f}). Mean acceptance fraction "
              f"{s['acceptance_mean']:.2f}. The {s['walkers']} walkers started at distinct "
              f"random draws among the {st['pool_finite']} of {st['pool']} prior draws with "
              "a finite likelihood (spread wider than the posterior).", ""]
    return lines


def _fit_section(s: dict[str, Any]) -> list[str]:
    ppc = s["ppc"]
    lines = ["## Does the model fit the data", "",
             "Posterior predictive check (Gelman, Meng & Stern 1996): PIT = P(a new "
             "measurement <= the measured zeta | data), from "
             f"{ppc['n_draws']} posterior draws; the table gives each point's central 99 % "
             "predictive interval, and a point is a misfit when it lies outside its "
             f"{100 * ppc['family_level']:.4g} % interval (99 % adjusted for the "
             f"{len(ppc['points'])} points, Bonferroni). "
             f"Chi-square discrepancy p-value: **{ppc['p_value']:.3g}** (misfit below "
             f"{ppc['alpha']:g}).", "",
             "| line | gamma | measured zeta | 99 % predictive interval | PIT | |",
             "|---|---|---|---|---|---|"]
    for p in ppc["points"]:
        lines.append(f"| {p['line'] if p['line'] is not None else p['point']} | "
                     f"{p['gamma']:g} | {p['zeta']:.4g} | {p['lower_99']:.4f} - "
                     f"{p['upper_99']:.4f} | {p['pit']:.3f} | "
                     + ("**misfit**" if p["outside_family"] else
                        "outside 99 %" if p["outside_99"] else "") + " |")
    return lines + [""]


def _identify_section(s: dict[str, Any]) -> list[str]:
    lines = ["## What the data determine", "",
             "Width ratio = width of the posterior 90 % interval over that of the prior "
             f"(truncated to the domain): below {IDENTIFIED_RATIO} the data identify the "
             f"parameter, {IDENTIFIED_RATIO}-{UNIDENTIFIED_RATIO} partly, above "
             f"{UNIDENTIFIED_RATIO} the posterior is about the prior.", "",
             "| parameter | prior 90 % | posterior mean | posterior 90 % | width ratio | "
             "verdict | R-hat | bulk ESS | tail ESS |", "|---|---|---|---|---|---|---|---|---|"]
    for n, p in s["parameters"].items():
        lines.append(f"| {n} | {_g(p['prior_q05'], n)} - {_g(p['prior_q95'], n)} | "
                     f"{_g(p['mean'], n)} | {_g(p['q05'], n)} - {_g(p['q95'], n)} | "
                     f"{p['width_ratio']:.2f} | {p['identified']} | {p['r_hat']:.4f} | "
                     f"{p['ess_bulk']:.0f} | {p['ess_tail']:.0f} |")
    names = list(s["parameters"])
    corr = s["posterior_correlation"]
    lines += ["", "Posterior correlation (stored draws):", "",
              "| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for a in names:
        lines.append(f"| {a} | " + " | ".join(f"{corr[a][b]:+.3f}" for b in names) + " |")
    lines += ["", "Principal directions of the posterior covariance in the prior's "
              "standardised coordinates, z(x) = (x - prior mean) / prior sd (log x for a "
              "log-scale prior), best determined first; terms below 0.1 of the leading one "
              "left out; width = 90 % width of the posterior along the direction over the "
              "prior's:", "", "| direction | width / prior's | |", "|---|---|---|"]
    for d in s["directions"]:
        lines.append(f"| {d['label']} | {d['width_ratio']:.3f} | "
                     f"{'determined' if d['identified'] else ''} |")
    return lines + [""]


def _truth_section(s: dict[str, Any]) -> list[str]:
    truth = s.get("truth") or {}
    if not truth:
        return []
    lines = ["## Known truth", "", "The study's `[data] truth` (a synthetic data set's true "
             "values) against the posterior:", "",
             "| parameter | true value | posterior 90 % | share of draws below the truth | "
             "inside 90 % |", "|---|---|---|---|---|"]
    for n, t in truth.items():
        p = s["parameters"][n]
        lines.append(f"| {n} | {_g(t['value'], n)} | {_g(p['q05'], n)} - {_g(p['q95'], n)} | "
                     f"{t['quantile']:.3f} | {'yes' if t['inside_90'] else '**no**'} |")
    return lines + [""]


def _predict_section(s: dict[str, Any], m: Mapping[str, Any]) -> list[str]:
    pr = s["predict"]
    lines = ["## Predicted zeta", ""]
    if not pr["gamma"]:
        return lines + ["No [predict] gamma list in the study file.", ""]
    lines += [f"At {m['rpm']:g} rpm, g = {m['gravity']:g} m/s^2, H = {m['depth']:g} m "
              "([model] table): posterior median and 90 % band of the model, and the 90 % "
              "band of a new measurement (model and noise).", "",
              "| gamma | median zeta | 90 % band (model) | 90 % band (measurement) |",
              "|---|---|---|---|"]
    for j, g in enumerate(pr["gamma"]):
        lines.append(f"| {g:g} | {pr['median'][j]:.4f} | {pr['q05'][j]:.4f} - "
                     f"{pr['q95'][j]:.4f} | {pr['q05_with_noise'][j]:.4f} - "
                     f"{pr['q95_with_noise'][j]:.4f} |")
    return lines + [""]


def calibration_report(attrs: Mapping[str, Any], s: dict[str, Any]) -> str:
    """Markdown report: findings, inputs, convergence, fit, identification, predictions.

    Parameters
    ----------
    attrs : mapping
        The global attributes of the study's InferenceData (its provenance).
    s : dict
        The study's summary (``summary.json``).
    """
    head = StudyHeader.of(attrs)
    lines = [_not_converged_line(s), ""] if not s["converged"] else []
    lines += [f"# {head.title}", "", *_findings(s), *_inputs(attrs, s, head),
              *_convergence(s), *_fit_section(s), *_identify_section(s), *_truth_section(s),
              *_predict_section(s, head.settings)]
    failed = s["predictive_draws_with_failed_solve"]
    lines += ["## The model's domain", "",
              "The prior is truncated to the model's domain (log-prior -inf where "
              "L >= cos(beta) - mu_0 sin(beta)). Posterior draws outside the domain: "
              f"**{s['posterior_draws_outside_domain']}** (none may be used: any would be "
              f"dropped). Of {s['proposals']} walker proposals, "
              f"{s['proposals_outside_domain']} fell outside the prior's support or the "
              f"domain and were rejected without a solve, and {s['proposals_failed_solve']} "
              "had a failed solve (log-likelihood -inf). Posterior-predictive draws with a "
              "failed solve: " + ", ".join(f"{k} {v}" for k, v in failed.items()) + ".", "",
              f"A parameter is named as held by its prior when more than {100 * BOUND_MASS:g} "
              f"% of its posterior lies within {100 * BOUND_WIDTH:g} % of the prior's width "
              "of an end of the prior's support.", "",
              "## Files", "",
              f"- `{head.name}.nc`: arviz InferenceData (groups posterior, "
              "posterior_predictive, observed_data (with the PIT values and 99 % intervals), "
              "sample_stats, prior; `arviz.from_netcdf`).",
              f"- `{head.name}/posterior.csv`: mean, 5/50/95 % quantiles, R-hat and bulk ESS "
              "per parameter of the stored draws (units in its comment line).", "",
              *figures_section(s.get("figures", []))]
    return "\n".join(lines)


def readme_findings(s: dict[str, Any]) -> list[str]:
    """A calibration's verdict per parameter, its convergence and its checks, as sentences."""
    out = [f"- {s['finding']}"] if "finding" in s else []
    conv = s.get("converged")
    out.append(f"- sampling {'converged' if conv else 'did NOT converge'} after "
               f"{s.get('n_steps', '?')} steps (largest R-hat {_fmt(s.get('r_hat_max'), '.3f')}, "
               f"smallest bulk ESS {_fmt(s.get('ess_bulk_min'), '.0f')})")
    params = s.get("parameters", {})
    if params:
        out.append("- what the data identify (90 % width against the prior's): " + ", ".join(
            f"{name} {p.get('identified', '?')} ({_fmt(p.get('width_ratio'), '.2f')})"
            for name, p in params.items()))
    checks = s.get("checks")
    if isinstance(checks, dict):
        out.append("- checks: " + ", ".join(f"{k} {v}" for k, v in checks.items()))
    return out


# ---------------------------------------------------------------------------
# The tradeoffs study: summary and report from its datasets (auger_uq.studies.tradeoffs)


findings = readme_findings


def load(path: str | Path) -> dict[str, Any]:
    """The dataset's global attributes: what the report reads besides the summary."""
    with xr.open_dataset(path) as root:
        return dict(root.attrs)


render = calibration_report
