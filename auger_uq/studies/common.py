"""What the study kinds share: the solver name and domain rule their datasets record, and
the last step of a kind (the figures in the summary, ``NAME/report.md`` written)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from auger_uq._base.atomic import write_text_atomic
from auger_uq.outputs.files import as_read_back
from auger_uq.spec.study_file import StudyConfig

BATCH_SOLVER = "auger_uq.model.batch (Radau IIA, per-sample error control)"

DOMAIN_RULE = ("auger_uq.scenario.zeta_model.DomainPredicate: eta in (0, r_o - r_i) and "
               "L = (mu_0/mu_s)(1 + 2 eta/(b cos beta)) < cos(beta) - mu_0 sin(beta), on each "
               "row's drill")


def finish(config: StudyConfig, out_dir: Path, summary: dict[str, Any], figs: list[Path],
            make_report: Callable[[dict[str, Any]], str]) -> dict[str, Any]:
    """Record the figures in the summary and write ``NAME/report.md``; return the summary."""
    summary["figures"] = [str(p.relative_to(out_dir)) for p in figs]
    write_text_atomic(out_dir / config.name / "report.md", make_report(as_read_back(summary)))
    return summary
