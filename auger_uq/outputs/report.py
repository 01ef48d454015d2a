"""What the reports of every kind share: the header read from a dataset's attributes,
number formats, the figures section and captions, and ``DIR/README.md``.

Each kind's summary and report are in its own module (``uq_report``, ``sweep_report``,
``transients_report``, ``breakdown_report``, ``tradeoffs_report``, ``calibration_report``,
``plan_report``); :func:`write_results_readme` collects every summary under an output
directory into its ``README.md`` with each kind's ``findings`` (:mod:`auger_uq.spec.kinds`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq._base.atomic import write_text_atomic
from auger_uq.outputs.plan_figures import PLAN_FIGURE_CAPTIONS
from auger_uq.outputs.table import number_text
from auger_uq.spec import kinds as registry


@dataclass(frozen=True)
class StudyHeader:
    """What a report says of its study, read from the dataset's global attributes.

    Parameters
    ----------
    name, kind, title : str
        The study's ``[study]`` name, kind and title.
    seed : int
        Its seed.
    settings : dict
        The model settings the dataset records (soil label, friction, gravity
        [m/s^2], rpm [rev/min], depth [m], solver; per kind, more).
    """

    name: str
    kind: str
    title: str
    seed: int
    settings: dict[str, Any]

    @classmethod
    def of(cls, attrs: Mapping[str, Any]) -> StudyHeader:
        """The header of a dataset's attributes (``study_name``, ``study_kind``, ...).

        Raises
        ------
        KeyError
            A dataset not written by a study (no ``study_name`` attribute).
        """
        return cls(name=str(attrs["study_name"]), kind=str(attrs["study_kind"]),
                   title=str(attrs["title"]), seed=int(attrs["seed"]),
                   settings=json.loads(str(attrs["study_settings"])))

    def model_line(self) -> str:
        """``soil II, friction mu_i, g = 9.81 m/s^2, 120 rpm, H = 1.0 m``."""
        m = self.settings
        return (f"soil {m['soil']}, friction {m['friction']}, g = {m['gravity']} m/s^2, "
                f"{m['rpm']:g} rpm, H = {m['depth']} m")


def _fmt(x: float | None, spec: str = ".3g") -> str:
    """A number for reading (``format(x, spec)``); ``n/a`` for None, NaN and inf."""
    return number_text(x, spec)


def _f(x: float | None, nd: int = 3) -> str:
    return _fmt(x, f".{nd}f")


def _g(x: float | None) -> str:
    return _fmt(x, ".3g")


def ranking_text(names: list[str], value: np.ndarray, half: np.ndarray) -> str:
    """Inputs in decreasing order, ``>`` between resolved neighbours, ``~`` for ties.

    Two neighbours are a tie when their intervals overlap
    (``|a - b| <= half_a + half_b``).
    """
    order = sorted(range(len(names)), key=lambda i: -float(value[i]))
    text = names[order[0]]
    for prev, cur in zip(order[:-1], order[1:], strict=True):
        tie = abs(float(value[prev]) - float(value[cur])) <= float(half[prev] + half[cur])
        text += (" ~ " if tie else " > ") + names[cur]
    return text


FIGURE_CAPTIONS: dict[str, str] = {
    # uq
    "shapley_stacked": "Shapley effects of zeta (model only, left) and of zeta_obs (with the "
                       "noise, right) against gamma, stacked: they sum to 1.",
    "indices": "Full first-order S1, independent total ST and Shapley effects against gamma, "
               "direct estimator (lines, 95 % bands) and PCE surrogate (dotted); a value its "
               "dataset flags is not drawn.",
    "zeta_bands": "zeta(gamma): 5-95 % band of the model alone and of a measurement (with the "
                  "noise), the mean, the nominal curve and the steady line.",
    "domain_map": "Box draws inside (dots) and outside (crosses) the model's domain in the two "
                  "inputs that drive leaving it most.",
    "pce_loo_error": "Leave-one-out error of the PCE per gamma against the flag threshold.",
    # sweep, transients
    "zeta_gamma": "zeta against gamma (linear, from 1) per soil at H: mu(I) at each rotation "
                  "rate, solid where the rig's v = 10-360 mm/min reaches and dashed beyond, "
                  "constant mu (dotted), the steady line zeta_s from its fixed point (1, 1) "
                  "and the measurement band of the study's noise (grey) (figs. 3 and 6 of the "
                  "paper).",
    "unify": "Transient zeta at H against the steady prediction Gamma = zeta_s, both soils, "
             "with the line zeta = Gamma (fig. 10 of the paper).",
    "profiles": "Profiles against depth at each penetration speed, the first 50 mm on a log "
                "axis beside 0 to H: u_i/v, u_s/v, tan(theta), zeta(h), pressure P, friction "
                "force Fr and torque T, with the analytic steady values (dashed) "
                "(figs. 7-9 of the paper).",
    # breakdown
    "breakdown": "|zeta - zeta_s| against gamma (median and 5-95 % over the inputs) per soil "
                 "and gravity, with the tolerances (dotted).",
    # tradeoffs
    "work_precision": "Error of zeta against the reference solver versus wall time per "
                      "sample, per integrator and tolerance, easy and hard case; vertical "
                      "dotted lines: runs stopped by their budget.",
    "uq_accuracy_cost": "Largest error of the total indices ST against the number of model "
                        "evaluations: Saltelli (median and range over replicates) and PCE by "
                        "degree (open markers: flagged), per case; dashed: the reference's "
                        "largest bootstrap half-width.",
    "ladder": "Per soil: calibration error of the steady line and the constant-mu transient "
              "against mu(I) per gamma bin with the validation points' largest errors (top), "
              "cost per point of each rung (middle), share of the fresh sample served by each "
              "rung (bottom).",
    # calibration
    "corner": "Posterior draws of the calibrated inputs: pairwise densities and marginals "
              "with the 5, 50 and 95 % quantiles, the correlation r in each pair panel and "
              "the combinations the data determine.",
    "marginals": "Marginal densities of each input: the prior truncated to the domain (grey) "
                 "and the posterior (line); dashed: the true value of [data] truth, if given.",
    "zeta_band": "Posterior-predictive zeta(gamma): 90 % bands of the model and of a "
                 "measurement (with the noise), the median, and the data with one standard "
                 "deviation of the noise model.",
    "ppc": "Posterior predictive check: the data against the 99 % and 90 % predictive bands "
           "and each point's 99 % interval, points outside marked (left); the chi-square "
           "discrepancy of the data against that of replicated data, per draw (right).",
}
FIGURE_CAPTIONS.update(PLAN_FIGURE_CAPTIONS)  # the plan kind (auger_uq/outputs/plan_figures.py)
"""Caption of every figure a study writes, by file stem (a ``_soil_X`` suffix names the
soil of a multi-soil study)."""


def figure_lines(figures: list[str]) -> list[str]:
    """One line per figure: its file name and its caption (:data:`FIGURE_CAPTIONS`)."""
    out = []
    for path in figures:
        base, _, soil = Path(path).stem.partition("_soil_")
        caption = FIGURE_CAPTIONS.get(base, "(no caption registered)")
        out.append(f"- `{Path(path).name}`: {caption}" + (f" Soil-{soil}." if soil else ""))
    return out


def figures_section(figures: list[str]) -> list[str]:
    """The ``## Figures`` section of a report: every figure with its caption."""
    return ["## Figures", "", *(figure_lines(figures) or ["(none)"]), ""]


def scene_lines(ds: xr.Dataset) -> list[str]:
    """The ``Soil: ...`` and ``Drill: ...`` lines of a report, from the dataset's attributes."""
    return [f"Soil: {ds.attrs.get('soil', 'not recorded')}.",
            f"Drill: {ds.attrs.get('drill', 'not recorded')}.", ""]


BENCHMARK_COMMAND_PREFIX = "$ python benchmarks/"
"""First line of a committed benchmark output (``benchmarks/results/*.txt``): the command
that wrote the rest of the file."""


def benchmark_outputs(out_dir: Path) -> list[tuple[str, str, list[str]]]:
    """The committed benchmark outputs beside the repository's ``results/``: per file of
    ``../benchmarks/results/*.txt`` that starts with its command, (file name, command, the
    output's lines); none for another output directory."""
    bench = out_dir.parent / "benchmarks" / "results"
    if out_dir.name != "results" or not bench.is_dir():
        return []
    out = []
    for path in sorted(bench.glob("*.txt")):
        first, *rest = path.read_text().rstrip("\n").splitlines() or [""]
        if first.startswith(BENCHMARK_COMMAND_PREFIX):
            out.append((path.name, first.removeprefix("$ "), rest))
    return out


def _benchmark_lines(outputs: list[tuple[str, str, list[str]]]) -> list[str]:
    """The README's Benchmarks section: each benchmark output (:func:`benchmark_outputs`)
    whole."""
    if not outputs:
        return []
    lines = ["## Benchmarks", "",
             "The committed outputs of the scripts in `benchmarks/` (speed against a baseline "
             "in one run, coverage, profiles), copied whole from `benchmarks/results/`; each "
             "file's first line is the command that wrote it, on this 2-core machine.", ""]
    for name, command, body in outputs:
        lines += [f"### `{command}`", "", f"[`benchmarks/results/{name}`]"
                  f"(../benchmarks/results/{name})", "", "```text", *body, "```", ""]
    return lines


def write_results_readme(out_dir: str | Path) -> Path:
    """Rebuild ``out_dir/README.md`` from every ``*/summary.json`` below it (and, for the
    repository's ``results/``, the committed benchmark outputs, :func:`benchmark_outputs`)."""
    out_dir = Path(out_dir)
    benchmarks = benchmark_outputs(out_dir)
    lines = ["# Results", "",
             "Generated by `auger-uq run` from the study files in `studies/`; every number "
             "in a study's section is read from its `summary.json`"
             + (", and the Benchmarks section copies the committed outputs in "
                "`benchmarks/results/`" if benchmarks else "")
             + ". Regenerate all of them with the command in the top-level README.", ""]
    for path in sorted(out_dir.glob("*/summary.json")):
        s = json.loads(path.read_text())
        name = s.get("study", path.parent.name)
        lines += [f"## {name} ({s.get('kind', '?')}, {s.get('run_seconds', '?')} s)", ""]
        lines += _findings(s)
        lines += ["", f"Details: [`{name}/report.md`]({name}/report.md)", ""]
    lines += _benchmark_lines(benchmarks)
    return write_text_atomic(out_dir / "README.md", "\n".join(lines))


def _findings(s: dict[str, Any]) -> list[str]:
    """A summary's README lines: its kind's ``findings`` (a kind not registered here: its
    ``finding``)."""
    kind = registry.kinds().get(s.get("kind"))
    return kind.findings(s) if kind is not None else registry.finding_line(s)
