"""The auger model as a UQ model: design rows in, zeta on a gamma grid out.

:class:`ZetaModel` is the callable the UQ engine evaluates: it takes a block
of design rows (sample, parameter) in physical units, pairs every row with
every gamma of the grid, solves all of them with the batch solver in one call
and returns zeta and the status per (sample, gamma). It is a frozen, picklable
dataclass, so the same object runs in-process, in worker processes or on a
Dask cluster.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import (
    FRICTION_LAWS,
    G_EARTH,
    MODEL_PARAMETERS,
    Geometry,
    InputError,
    eta_fits_groove,
    geometry_is_valid,
    soil_preset,
)
from auger_uq.model.physics import domain_code_arrays, steady_state_arrays


def check_model_options(parameters: tuple[str, ...], friction: str) -> None:
    """Design columns are model parameters and the friction law is known (one rule).

    Raises
    ------
    InputError
        Naming the bad value and the valid ones.
    """
    for p in parameters:
        if p not in MODEL_PARAMETERS:
            raise InputError(f"parameter must be one of {list(MODEL_PARAMETERS)}, got {p!r}")
    if friction not in FRICTION_LAWS:
        raise InputError(f"friction must be one of {list(FRICTION_LAWS)}, got {friction!r}")


@dataclass(frozen=True)
class ZetaModel:
    """zeta(gamma) of the transient model for design rows.

    Parameters
    ----------
    parameters : tuple of str
        Names of the design columns, each one of :data:`MODEL_PARAMETERS` (soil values
        and the drill's r_i, r_o, pitch [SI], per row).
    gamma : tuple of float
        Speed ratios [-] at which zeta is computed for every row. gamma is held fixed:
        with the pitch a design column, each row's penetration speed is
        omega b / (2 pi gamma) with its own b (eq. L3).
    soil : {"I", "II"}
        Preset for the parameters not in the design.
    rpm : float
        Rotation rate [rev/min].
    friction : {"mu_i", "constant"}
        Friction law.
    gravity : float
        g [m/s^2].
    depth : float
        Target depth H [m].
    options : BatchOptions
        Numerical settings of the batch solver.
    output : {"zeta", "gap"}
        "zeta": the transient zeta; "gap": |zeta - zeta_s| (the departure from
        the steady line).
    geometry : Geometry
        The drill for r_i, r_o, pitch not in the design (default: the paper's).
    soil_values : tuple of (str, float)
        A user soil: (field, value) pairs of :class:`~auger_uq.model.params.Soil` that replace
        the preset's for the parameters not in the design (``()``: the preset).
    """

    parameters: tuple[str, ...]
    gamma: tuple[float, ...]
    soil: str = "II"
    rpm: float = 120.0
    friction: str = "mu_i"
    gravity: float = G_EARTH
    depth: float = 1.0
    options: BatchOptions = field(default_factory=BatchOptions)
    output: str = "zeta"
    geometry: Geometry = field(default_factory=Geometry)
    soil_values: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        check_model_options(self.parameters, self.friction)
        if self.output not in ("zeta", "gap"):
            raise InputError(f"output must be one of ['zeta', 'gap'], got {self.output!r}")

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Solve every (row, gamma) pair.

        Parameters
        ----------
        x : ndarray, shape (sample, parameter)
            Design rows in the order of :attr:`parameters` [physical units].

        Returns
        -------
        zeta, status : ndarray, shape (sample, gamma)
            zeta [-] (or |zeta - zeta_s|) and the status code per point.
        """
        x = np.asarray(x, dtype=float)
        n, k = x.shape
        if k != len(self.parameters):
            raise ValueError(f"x: expected {len(self.parameters)} columns, got {k}")
        g = np.asarray(self.gamma, dtype=float)
        cols = {p: np.repeat(x[:, j], g.size) for j, p in enumerate(self.parameters)}
        for name, value in self.soil_values:
            if name in MODEL_PARAMETERS and name not in cols:
                cols[name] = value
        res = solve_batch(np.tile(g, n), soil=self.soil, rpm=self.rpm, gravity=self.gravity,
                          depth=self.depth, friction=self.friction, options=self.options,
                          geometry=self.geometry, **cols)
        out = res.zeta if self.output == "zeta" else np.abs(res.zeta - res.zeta_steady)
        return out.reshape(n, g.size), res.status.reshape(n, g.size)


DOMAIN_INPUTS: tuple[str, ...] = ("mu_s", "mu_0", "eta", "r_i", "r_o", "pitch")
"""The parameters the domain rule reads (mu_bar = mu_s, mu_0, eta and the drill)."""


@dataclass(frozen=True)
class DomainPredicate:
    """Is a design row inside the model's domain? (analytic, no solve, vectorised)

    A row is inside when its drill is valid and its layer fits the groove (r_i > 0,
    pitch > 0, eta in (0, r_o - r_i) by :func:`~auger_uq.model.params.eta_fits_groove`, the
    solvers' rule: else INVALID_INPUT, code 4), and, with
    L = (mu_0/mu_s)(1 + 2 eta/(b cos beta)), a steady root exists (L < 1, else code 1)
    and the steady line falls (L < cos(beta) - mu_0 sin(beta), else code 2), with beta
    of eq. L1 on the row's r_i, eta and pitch. These are the checks and the order of
    :func:`auger_uq.model.batch.solve_batch` and of :func:`auger_uq.model.physics.domain_code`,
    here on numpy arrays with the same formulas.

    Parameters
    ----------
    parameters : tuple of str
        Names of the first design columns (extra columns, e.g. the noise, are ignored).
        Columns named mu_s, mu_0, eta, r_i, r_o or pitch give that value per row [SI].
    soil : {"I", "II"}
        Preset for the parameters not in the design.
    geometry : Geometry
        The drill for r_i, r_o, pitch not in the design (default: the paper's).
    soil_values : tuple of (str, float)
        A user soil's (field, value) pairs replacing the preset's (``()``: the preset).
    """

    parameters: tuple[str, ...]
    soil: str = "II"
    geometry: Geometry = field(default_factory=Geometry)
    soil_values: tuple[tuple[str, float], ...] = ()

    @property
    def reads(self) -> tuple[int, ...]:
        """Design columns the rule depends on: those of :data:`DOMAIN_INPUTS`."""
        return tuple(j for j, p in enumerate(self.parameters) if p in DOMAIN_INPUTS)

    def values(self, x: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """The rule's inputs per row: design columns, else the soil's and the drill's values.

        Parameters
        ----------
        x : ndarray, shape (sample, parameter)
            Design rows [SI].

        Returns
        -------
        dict
            :data:`DOMAIN_INPUTS` -> array of shape (sample,) [SI].
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        preset = soil_preset(self.soil)
        fixed = {**{k: getattr(preset, k) for k in ("mu_s", "mu_0", "eta")},
                 **dict(self.soil_values),
                 **{k: getattr(self.geometry, k) for k in ("r_i", "r_o", "pitch")}}
        col = {p: x[:, j] for j, p in enumerate(self.parameters)}
        return {k: col[k] if k in col else np.full(x.shape[0], float(fixed[k]))
                for k in DOMAIN_INPUTS}

    def code(self, x: NDArray[np.float64]) -> NDArray[np.int64]:
        """Status code per row: 0 inside, 1 no steady root, 2 rising line, 4 invalid input."""
        v = self.values(x)
        eta, pitch = v["eta"], v["pitch"]
        out = domain_code_arrays(v["mu_s"], v["mu_0"], eta, v["r_i"], pitch)
        fits = geometry_is_valid(v["r_i"], v["r_o"], pitch) & eta_fits_groove(eta, v["r_i"],
                                                                              v["r_o"])
        out[~fits] = 4
        return out

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return self.code(x) == 0


@dataclass(frozen=True)
class SteadySlopeCoordinates:
    """Design rows with mu_0 replaced by the steady line's slope magnitude: the coordinates
    of a study's PCE surrogate under ``[pce] coordinates = "steady_slope"``.

    The steady line is zeta_s = 1 - s (gamma - 1) (eq. prediction14), with
    s = (s_o cos(beta) / s_i)(cot(beta) + cot(theta_s)) > 0 inside the domain and s -> 0 at
    its edge (the line stops falling). At large gamma zeta rises steeply toward that edge
    (most of the prior collects little, rows near the edge much), and a polynomial in
    mu_0 fits the rise poorly; in (mu_s, s, eta, I_0) it is smooth. Measured on
    sobol_soil_II's PCE design at gamma = 100 (12 288 points fitted, 4 096 held out, degree
    10, the best of zeta, sqrt zeta and log zeta): held-out error 1.1e-3 of Var(zeta) against
    6.7e-3 in the inputs, 4.2e-4 against 2.5e-3 at gamma = 54.9, about the same at 30.1
    (``benchmarks/surrogate_coordinates.py``). s does not depend on gamma, so one map serves
    every output column. Rows outside the domain (no steady root) get s = 0, the edge.

    Parameters
    ----------
    domain : DomainPredicate
        The study's domain rule: its parameter names (mu_0 among them) and the soil and
        drill values of the parameters that are not design columns.
    """

    domain: DomainPredicate

    def __post_init__(self) -> None:
        if "mu_0" not in self.domain.parameters:
            raise ValueError("SteadySlopeCoordinates: mu_0 must be a design column, got "
                             f"{list(self.domain.parameters)}")

    @property
    def replaces(self) -> tuple[int, ...]:
        """The design column this map changes: that of mu_0."""
        return (self.domain.parameters.index("mu_0"),)

    def slope(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """s = (1 - zeta_s) / (gamma - 1) per row [-]; 0 where no steady root exists."""
        v = self.domain.values(x)
        zeta_s, _ = steady_state_arrays(2.0, v["mu_s"], v["mu_0"], v["eta"], v["r_i"],
                                        v["pitch"])
        s = 1.0 - zeta_s
        return np.where(np.isfinite(s), s, 0.0)

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.array(x, dtype=float, copy=True)
        out[:, self.replaces[0]] = self.slope(out)
        return out
