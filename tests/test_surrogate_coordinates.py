"""The steady-slope coordinates of a study's surrogate: the map, and the [pce] field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from auger_uq._base.errors import StudyError
from auger_uq.model.physics import steady_state_arrays
from auger_uq.scenario.priors import study_inputs
from auger_uq.scenario.zeta_model import DomainPredicate, SteadySlopeCoordinates
from auger_uq.spec.study_file import load_study
from auger_uq.uq.dependent import TruncatedPrior

NAMES = ("mu_s", "mu_0", "eta", "I_0")


def _inside_draws(soil: str, n: int = 4000) -> np.ndarray:
    domain = DomainPredicate(NAMES, soil)
    prior = TruncatedPrior(tuple(study_inputs(soil, NAMES)), domain, domain.reads)
    return prior.sample(n, np.random.default_rng(3))[0]


@pytest.mark.parametrize("soil", ["I", "II"])
def test_the_slope_is_that_of_the_steady_line_at_every_gamma(soil: str) -> None:
    """s = (1 - zeta_s(gamma)) / (gamma - 1) at any gamma (eq. prediction14 is a line), > 0
    on every draw inside the domain; only the mu_0 column changes."""
    x = _inside_draws(soil)
    coords = SteadySlopeCoordinates(DomainPredicate(NAMES, soil))
    out = coords(x)
    assert coords.replaces == (1,)
    assert np.array_equal(np.delete(out, 1, axis=1), np.delete(x, 1, axis=1))
    for gamma in (7.0, 40.0):
        zeta_s, _ = steady_state_arrays(gamma, x[:, 0], x[:, 1], x[:, 2], 0.0155, 0.0120)
        np.testing.assert_allclose(out[:, 1], (1.0 - zeta_s) / (gamma - 1.0), rtol=1e-12)
    assert np.all(out[:, 1] > 0.0)


def test_the_slope_vanishes_at_the_domains_edge() -> None:
    """On mu_0 bisected to the edge where the line stops falling (code 0 -> 2), s -> 0;
    rows without a steady root get the edge value 0."""
    domain = DomainPredicate(NAMES, "II")
    coords = SteadySlopeCoordinates(domain)
    lo, hi = 0.40, 0.60  # inside at 0.40, outside at 0.60 (nominal mu_s, eta, I_0)
    row = lambda m: np.array([[0.60086, m, 0.00105, 0.58]])  # noqa: E731
    assert domain.code(row(lo))[0] == 0 and domain.code(row(hi))[0] != 0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if domain.code(row(mid))[0] == 0 else (lo, mid)
    assert 0.0 < coords(row(lo))[0, 1] < 1e-9
    assert coords(np.array([[0.30, 0.60, 0.0015, 0.58]]))[0, 1] == 0.0  # L >= 1: no root


def test_the_map_needs_mu_0() -> None:
    with pytest.raises(ValueError, match="mu_0 must be a design column"):
        SteadySlopeCoordinates(DomainPredicate(("mu_s", "eta"), "II"))


STUDY = """[study]
name = "c"
kind = "uq"
[inputs]
names = {names}
[pce]
coordinates = {value}
"""


@pytest.mark.parametrize(("names", "value", "message"), [
    ('["mu_s", "mu_0"]', '"slope"', "[pce] coordinates: must be one of ['inputs', "
                                    "'steady_slope']"),
    ('["mu_s", "eta"]', '"steady_slope"', "[pce] coordinates: 'steady_slope' needs mu_0"),
])
def test_the_study_field_names_its_values(tmp_path: Path, names: str, value: str,
                                          message: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(STUDY.format(names=names, value=value))
    with pytest.raises(StudyError) as err:
        load_study(path)
    assert message in str(err.value)


def test_the_study_field_is_read(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(STUDY.format(names='["mu_s", "mu_0"]', value='"steady_slope"'))
    assert load_study(path).pce.coordinates == "steady_slope"
