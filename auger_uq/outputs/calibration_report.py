"""``report.md`` of a calibration study, from its dataset's attributes and its summary."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from auger_uq.calibration.posterior import IDENTIFIED_RATIO, UNIDENTIFIED_RATIO
from auger_uq.outputs.report import StudyHeader, figures_section


def _g(x: float, name: str = "") -> str:
    return f"{1e3 * x:.4g} mm" if name == "eta" else f"{x:.4g}"


def calibration_report(attrs: Mapping[str, Any], s: dict[str, Any]) -> str:
    """Markdown report: convergence, identification, predictions, domain counts.

    Parameters
    ----------
    attrs : mapping
        The global attributes of the study's InferenceData (its provenance).
    s : dict
        The study's summary (``summary.json``).
    """
    head = StudyHeader.of(attrs)
    m, t = head.settings, s["targets"]
    soil = ("the [soil] table" if m["soil"] == "user" else f"the Soil-{m['soil']} preset")
    lines = [f"# {head.title}", "",
             f"Study `{head.name}` (kind `calibration`, seed {head.seed}): posterior of "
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
    lines += ["", "## Convergence", ""]
    if s["converged"]:
        lines.append(f"Converged after {s['n_steps']} steps of {s['walkers']} walkers "
                     f"({s['sampling_seconds']} s): every R-hat <= {t['r_hat_max']} "
                     f"(largest {s['r_hat_max']:.4f}) and every bulk ESS >= "
                     f"{t['ess_bulk_min']:g} (smallest {s['ess_bulk_min']:.0f}; tail ESS "
                     f"smallest {s['ess_tail_min']:.0f}), on the second half of the run.")
    else:
        lines.append(f"**Not converged: the step budget of {s['n_steps']} steps was reached** "
                     f"({s['sampling_seconds']} s) with largest R-hat {s['r_hat_max']:.4f} "
                     f"(target <= {t['r_hat_max']}) and smallest bulk ESS "
                     f"{s['ess_bulk_min']:.0f} (target >= {t['ess_bulk_min']:g}). The "
                     "numbers below are provisional; raise [mcmc] max_steps.")
    lines += ["", f"Mean acceptance fraction {s['acceptance_mean']:.2f}; "
              f"{s['n_posterior_draws']} posterior draws (the second half of the run) "
              f"give the quantiles below.", "",
              "## What the data identify", "",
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
    pr = s["predict"]
    lines += ["", "## Predicted zeta", ""]
    if pr["gamma"]:
        lines += [f"At {m['rpm']:g} rpm, g = {m['gravity']:g} m/s^2, H = {m['depth']:g} m "
                  "([model] table): posterior median and 90 % band of the model, and the 90 % "
                  "band of a new measurement (model and noise).", "",
                  "| gamma | median zeta | 90 % band (model) | 90 % band (measurement) |",
                  "|---|---|---|---|"]
        for j, g in enumerate(pr["gamma"]):
            lines.append(f"| {g:g} | {pr['median'][j]:.4f} | {pr['q05'][j]:.4f} - "
                         f"{pr['q95'][j]:.4f} | {pr['q05_with_noise'][j]:.4f} - "
                         f"{pr['q95_with_noise'][j]:.4f} |")
    else:
        lines.append("No [predict] gamma list in the study file.")
    failed = s["predictive_draws_with_failed_solve"]
    lines += ["", "## The model's domain", "",
              f"The prior is truncated to the model's domain (log-prior -inf where "
              "L >= cos(beta) - mu_0 sin(beta)). Posterior draws outside the domain: "
              f"**{s['posterior_draws_outside_domain']}** (none may be used: any would be "
              f"dropped). Of {s['proposals']} walker proposals, "
              f"{s['proposals_outside_domain']} fell outside the prior's support or the "
              f"domain and were rejected without a solve, and {s['proposals_failed_solve']} "
              "had a failed solve (log-likelihood -inf). Posterior-predictive draws with a "
              "failed solve: " + ", ".join(f"{k} {v}" for k, v in failed.items()) + ".", "",
              "## Files", "",
              f"- `{head.name}.nc`: arviz InferenceData (groups posterior, "
              "posterior_predictive, observed_data, sample_stats, prior; "
              "`arviz.from_netcdf`).", "", *figures_section(s.get("figures", []))]
    return "\n".join(lines)
