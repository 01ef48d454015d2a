"""A ladder of models: per (sample, gamma), the cheapest model known to be accurate enough.

Rungs, cheapest first (:data:`RUNGS`):

0. ``steady``: the analytic steady line zeta_s (eqs. prediction11, prediction14)
   with mu_bar = mu_s; microseconds per point.
1. ``constant``: the transient model with constant mu = mu_s (batch solver,
   ``friction="constant"``).
2. ``mu_i``: the transient model with mu(I) (batch solver, ``friction="mu_i"``),
   the top rung and the reference of the ladder.

A study states the accuracy it needs in zeta (default 1e-3). A lower rung
serves a point only where its error against the top rung is *known* to be
within that accuracy, from a measured error model (:class:`ErrorModel`):

- Calibration (:func:`calibrate_error_model`): for one soil, the prior box of
  :func:`auger_uq.scenario.priors.default_priors` (mu_s, mu_0, eta, I_0) is cut into
  cells: gamma bins with log-spaced edges on [1.01, 200] times equal-probability
  slices of eta (the input that drives the rung errors: the rank correlation of
  log error with eta is 0.6-0.96 for both lower rungs and both soils, against
  <= 0.6 for the others). In every cell, ``n_points`` scrambled Sobol' points in
  five dimensions (the four inputs through their prior ppf, eta restricted to its
  slice, log gamma uniform within the bin) plus the 2^4 corners of the cell at
  both gamma edges are solved with every rung; the error of a lower rung is
  |zeta_rung - zeta_top|.
- Bounds, two per rung and point, both measured; the smaller one is used:

  * cell envelope ``safety * max(error over the cell) + top_error``;
  * trend bound ``safety * exp(trend(x, gamma) + margin_cell) + top_error``: a
    cubic polynomial trend of log(error + 1e-7) in the scaled inputs and
    log(gamma - 1), least-squares fitted on a separate Sobol' design over the
    whole box (``n_trend`` points), and ``margin_cell`` the largest residual of
    the cell's points about it (split conformal: the cell's points were not
    used in the fit). With a constant trend this is the cell envelope; the
    trend follows the error across the cell, so the bound is tighter where
    the error is small.

  With n exchangeable calibration points in a cell, a fresh point from the same
  distribution exceeds the cell's maximum (or maximum residual) with
  probability <= 1/(n + 1); the corners cover the extremes of the cell (the
  errors are close to monotone in each input over these narrow boxes); the
  safety factor (default 2) covers the remaining tail. ``top_error`` is the top
  rung's own numerical error (batch solver against the reference solver at
  rtol 1e-10: at most 4e-6 over 1000 samples in ``benchmarks/bench_solver.py``;
  :data:`TOP_RUNG_ERROR` = 1e-5). A fresh, independent sample checks the
  bounds (``tests/test_ladder.py``, :mod:`auger_uq.studies.tradeoffs`): on 4096 fresh
  points per soil (gamma log-uniform on [1.01, 200]) no point exceeded its
  bound, the largest ratio of actual error to bound was 0.5-0.75.
- A rung is *unusable* in a cell (no claim, bound NaN) when fewer than
  :data:`MIN_POINTS` calibration points were valid there or when the rung failed
  (status != ok) on any point where the top rung succeeded.

Selection (:func:`select_rungs`): the cheapest rung whose bound in the point's
cell is <= accuracy; the top rung when none is. The error model makes no claim
outside what was calibrated, so these points go to the top rung with a reason
(:class:`RungReason`): inputs outside the prior box, gamma outside the bins
(1 < gamma < 1.01 or gamma > 200),
or outside the model's domain (the steady line rises, status ``rising_line``;
the calibration uses status-ok points only). Invalid inputs, gamma <= 1 (status
``choking``) and no steady root (``no_steady_root``) are not evaluated: rung -1,
zeta and error estimate NaN, and the status says why.

Evaluation (:func:`evaluate_ladder`) runs each rung on its points in one batch;
a lower rung that fails at a point (status != ok) hands the point to the next
rung (reason ``escalated``). The result records the rung and the error estimate
per point, wall times per rung and the measured cost of running the top rung
everywhere.

The error model holds for the settings it was calibrated with (rotation rate,
gravity, depth, batch options, the default geometry, the soil preset's mu_2,
rho and N); calibrate again for others.

References
----------
Feng et al., J. Fluid Mech. 935, A26 (2022), eqs. prediction11, prediction14
(steady line), section 3 (transient model), eq. granularfriction (mu(I)).
Vovk, V., Gammerman, A. & Shafer, G. (2005). Algorithmic Learning in a Random
World, Springer, chapter 2 (conformal prediction; the split version uses a
held-out calibration set).
David, H. A. & Nagaraja, H. N. (2003). Order Statistics, 3rd ed., Wiley,
section 2.5 (a fresh exchangeable draw exceeds the maximum of n with probability
1/(n + 1)).
"""

from __future__ import annotations

from auger_uq.scenario.ladder.calibration import (  # noqa: F401 (the package's names)
    CalibrationSettings,
    CalibrationSolves,
    calibrate_error_model,
)
from auger_uq.scenario.ladder.error_model import (  # noqa: F401 (the package's names)
    ErrorModel,
    load_error_model,
    trend_features,
)
from auger_uq.scenario.ladder.rungs import (  # noqa: F401 (the package's names)
    ERROR_FLOOR,
    GAMMA_EDGES,
    MIN_POINTS,
    PARAMETERS,
    RUNGS,
    SAFETY,
    TOP,
    TOP_RUNG_ERROR,
    TREND_DEGREE,
    PriorBox,
    Rung,
    RungReason,
    _run_rung,
    default_prior_box,
    reason_attrs,
)
from auger_uq.scenario.ladder.selection import (  # noqa: F401 (the package's names)
    LadderResult,
    RungSelection,
    _pre_status,
    evaluate_ladder,
    select_rungs,
)
