"""Probability distributions of the uncertain inputs and their one translation to SALib/chaospy.

Every distribution is a frozen dataclass whose fields carry one fixed meaning
(unlike SALib's ``dists``, which changes what ``bounds`` means). A design on
the unit hypercube ``u`` in [0, 1]^k is mapped to physical values with
:meth:`Distribution.ppf` (the inverse CDF, an isoprobabilistic transform), so
SALib only ever samples the unit hypercube and its ``dists`` is never used.

This module is the only place that talks to SALib's problem dictionaries and
to chaospy's distribution objects: :func:`to_salib_problem`,
:func:`to_chaospy_joint` and the ``to_chaospy`` methods.

References
----------
Rosenblatt, M. (1952). Remarks on a multivariate transformation.
Ann. Math. Statist. 23(3), 470-472 (inverse-CDF transform of independent inputs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import chaospy
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

__all__ = [
    "Distribution",
    "LogNormal",
    "LogUniform",
    "Normal",
    "TruncatedNormal",
    "UncertainInput",
    "Uniform",
    "from_unit_hypercube",
    "to_chaospy_joint",
    "to_salib_problem",
]


def _finite(cls: str, name: str, value: object) -> float:
    """Return ``value`` as float or raise ValueError naming ``cls.name``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{cls}.{name}: must be a finite real number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"{cls}.{name}: must be a finite real number, got {value!r}")
    return float(value)


def _as_float(obj: object, name: str) -> float:
    """Validate field ``name`` of a frozen dataclass as a finite number and store it as float."""
    value = _finite(type(obj).__name__, name, getattr(obj, name))
    object.__setattr__(obj, name, value)
    return value


def _check_unit(u: ArrayLike) -> NDArray[np.float64]:
    """Return ``u`` as a float array, raising ValueError unless every value is in [0, 1]."""
    arr = np.asarray(u, dtype=float)
    if not np.all((arr >= 0.0) & (arr <= 1.0)):
        raise ValueError("ppf: u must lie in [0, 1] (unit-hypercube samples)")
    return arr


@dataclass(frozen=True)
class Distribution:
    """Base class of the marginal distributions of independent uncertain inputs.

    Subclasses define ``ppf`` (inverse CDF), ``to_chaospy``, ``mean``, ``std``
    and ``support``. Build one from a TOML table with :meth:`from_dict`.
    """

    kind: ClassVar[str] = ""
    """Name used in TOML tables (``dist = "uniform"``)."""

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        """Inverse cumulative distribution function.

        Parameters
        ----------
        u : array_like
            Probabilities in [0, 1] (e.g. unit-hypercube design points) [-].

        Returns
        -------
        ndarray
            Quantiles, same shape as ``u`` [units of the input].
        """
        raise NotImplementedError

    def to_chaospy(self) -> chaospy.Distribution:
        """The same distribution as a chaospy object."""
        raise NotImplementedError

    @property
    def mean(self) -> float:
        """Closed-form mean [units of the input]."""
        raise NotImplementedError

    @property
    def std(self) -> float:
        """Closed-form standard deviation [units of the input]."""
        raise NotImplementedError

    @property
    def support(self) -> tuple[float, float]:
        """Closed support ``(lower, upper)``; infinite ends are ``-inf``/``inf``."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """TOML-style table, the inverse of :meth:`from_dict`."""
        return {"dist": self.kind, **{f.name: getattr(self, f.name) for f in fields(self)}}

    @staticmethod
    def from_dict(table: Mapping[str, Any]) -> Distribution:
        """Build a distribution from a TOML table such as ``{dist="uniform", lower=0, upper=1}``.

        Parameters
        ----------
        table : mapping
            ``dist`` (one of ``uniform``, ``normal``, ``truncated_normal``,
            ``log_uniform``, ``log_normal``, ``tan_uniform``) and the fields of that class.

        Returns
        -------
        Distribution

        Raises
        ------
        ValueError
            Naming the offending key and its valid values or range.
        """
        if not isinstance(table, Mapping):
            raise ValueError(f"distribution: must be a table, got {table!r}")
        valid = ", ".join(repr(k) for k in _KINDS)
        if "dist" not in table:
            raise ValueError(f"dist: missing key; valid values: {valid}")
        kind = table["dist"]
        if kind not in _KINDS:
            raise ValueError(f"dist: {kind!r} is not one of {valid}")
        cls = _KINDS[kind]
        names = [f.name for f in fields(cls)]
        for key in table:
            if key != "dist" and key not in names:
                raise ValueError(
                    f"{key}: unknown key for dist={kind!r}; valid keys: dist, {', '.join(names)}"
                )
        missing = [n for n in names if n not in table]
        if missing:
            raise ValueError(f"{missing[0]}: missing key for dist={kind!r}; required: {names}")
        return cls(**{n: table[n] for n in names})


@dataclass(frozen=True)
class Uniform(Distribution):
    """Uniform distribution on [lower, upper].

    Parameters
    ----------
    lower, upper : float
        Bounds, ``lower < upper`` [units of the input].
    """

    kind: ClassVar[str] = "uniform"
    lower: float
    upper: float

    def __post_init__(self) -> None:
        lo = _as_float(self, "lower")
        hi = _as_float(self, "upper")
        if not hi > lo:
            raise ValueError(f"Uniform.upper: must be greater than lower={lo:g}, got {hi:g}")

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        return self.lower + _check_unit(u) * (self.upper - self.lower)

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.Uniform(self.lower, self.upper)

    @property
    def mean(self) -> float:
        return 0.5 * (self.lower + self.upper)

    @property
    def std(self) -> float:
        return (self.upper - self.lower) / math.sqrt(12.0)

    @property
    def support(self) -> tuple[float, float]:
        return (self.lower, self.upper)


@dataclass(frozen=True)
class Normal(Distribution):
    """Normal distribution N(mu, sigma^2).

    Parameters
    ----------
    mu : float
        Mean [units of the input].
    sigma : float
        Standard deviation, > 0 [units of the input].
    """

    kind: ClassVar[str] = "normal"
    mu: float
    sigma: float

    def __post_init__(self) -> None:
        _as_float(self, "mu")
        if not _as_float(self, "sigma") > 0.0:
            raise ValueError(f"Normal.sigma: must be > 0, got {self.sigma:g}")

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        return self.mu + self.sigma * special.ndtri(_check_unit(u))

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.Normal(self.mu, self.sigma)

    @property
    def mean(self) -> float:
        return float(self.mu)

    @property
    def std(self) -> float:
        return float(self.sigma)

    @property
    def support(self) -> tuple[float, float]:
        return (-math.inf, math.inf)


@dataclass(frozen=True)
class TruncatedNormal(Distribution):
    """Normal N(mu, sigma^2) truncated to [lower, upper].

    Parameters
    ----------
    mu : float
        Location of the parent normal [units of the input].
    sigma : float
        Scale of the parent normal, > 0 [units of the input].
    lower, upper : float
        Truncation bounds in physical units, ``lower < upper``
        [units of the input].

    References
    ----------
    Johnson, Kotz & Balakrishnan (1994), Continuous Univariate Distributions,
    vol. 1, 2nd ed., section 10.1 (mean and variance of the truncated normal).
    """

    kind: ClassVar[str] = "truncated_normal"
    mu: float
    sigma: float
    lower: float
    upper: float

    def __post_init__(self) -> None:
        _as_float(self, "mu")
        if not _as_float(self, "sigma") > 0.0:
            raise ValueError(f"TruncatedNormal.sigma: must be > 0, got {self.sigma:g}")
        lo = _as_float(self, "lower")
        hi = _as_float(self, "upper")
        if not hi > lo:
            raise ValueError(
                f"TruncatedNormal.upper: must be greater than lower={lo:g}, got {hi:g}"
            )
        if not self._mass() > 0.0:
            raise ValueError(
                "TruncatedNormal.lower: [lower, upper] carries no probability mass under "
                f"N(mu={self.mu:g}, sigma={self.sigma:g})"
            )

    def _standard_bounds(self) -> tuple[float, float]:
        return ((self.lower - self.mu) / self.sigma, (self.upper - self.mu) / self.sigma)

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        u = _check_unit(u)
        alpha, beta = self._standard_bounds()
        if alpha > 0.0:  # mass in the upper tail: reflect to keep precision
            z = -_std_truncnorm_ppf(1.0 - u, -beta, -alpha)
        else:
            z = _std_truncnorm_ppf(u, alpha, beta)
        return np.clip(self.mu + self.sigma * z, self.lower, self.upper)

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.TruncNormal(lower=self.lower, upper=self.upper, mu=self.mu, sigma=self.sigma)

    def _mass(self) -> float:
        """Probability of [lower, upper] under the parent normal (tail-accurate)."""
        alpha, beta = self._standard_bounds()
        if alpha > 0.0:
            return float(special.ndtr(-alpha) - special.ndtr(-beta))
        return float(special.ndtr(beta) - special.ndtr(alpha))

    def _moments(self) -> tuple[float, float]:
        alpha, beta = self._standard_bounds()
        mass = self._mass()
        pa, pb = math.exp(-0.5 * alpha**2), math.exp(-0.5 * beta**2)
        pa, pb = pa / math.sqrt(2.0 * math.pi), pb / math.sqrt(2.0 * math.pi)
        mean_z = (pa - pb) / mass
        var_z = 1.0 + (alpha * pa - beta * pb) / mass - mean_z**2
        return self.mu + self.sigma * mean_z, self.sigma * math.sqrt(max(var_z, 0.0))

    @property
    def mean(self) -> float:
        return self._moments()[0]

    @property
    def std(self) -> float:
        return self._moments()[1]

    @property
    def support(self) -> tuple[float, float]:
        return (self.lower, self.upper)


def _std_truncnorm_ppf(u: NDArray[np.float64], alpha: float, beta: float) -> NDArray[np.float64]:
    """Inverse CDF of the standard normal truncated to [alpha, beta], for alpha <= 0."""
    pa, pb = special.ndtr(alpha), special.ndtr(beta)
    return special.ndtri(pa + u * (pb - pa))


@dataclass(frozen=True)
class LogUniform(Distribution):
    """Log-uniform (reciprocal) distribution: ln X ~ Uniform(ln lower, ln upper).

    Parameters
    ----------
    lower, upper : float
        Bounds of X in physical units, ``0 < lower < upper`` [units of the input].

    Notes
    -----
    chaospy's ``LogUniform(a, b)`` takes the bounds of ln X; the translation
    in :meth:`to_chaospy` passes ``ln lower`` and ``ln upper``.
    """

    kind: ClassVar[str] = "log_uniform"
    lower: float
    upper: float

    def __post_init__(self) -> None:
        lo = _as_float(self, "lower")
        hi = _as_float(self, "upper")
        if not lo > 0.0:
            raise ValueError(f"LogUniform.lower: must be > 0, got {lo:g}")
        if not hi > lo:
            raise ValueError(f"LogUniform.upper: must be greater than lower={lo:g}, got {hi:g}")

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        a, b = math.log(self.lower), math.log(self.upper)
        return np.clip(np.exp(a + _check_unit(u) * (b - a)), self.lower, self.upper)

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.LogUniform(math.log(self.lower), math.log(self.upper))

    @property
    def mean(self) -> float:
        return (self.upper - self.lower) / math.log(self.upper / self.lower)

    @property
    def std(self) -> float:
        second = (self.upper**2 - self.lower**2) / (2.0 * math.log(self.upper / self.lower))
        return math.sqrt(max(second - self.mean**2, 0.0))

    @property
    def support(self) -> tuple[float, float]:
        return (self.lower, self.upper)


@dataclass(frozen=True)
class TanUniform(Distribution):
    """X = tan(phi) with the angle phi uniform on [lower_deg, upper_deg] degrees.

    The prior of a friction coefficient read off an angle of repose: mu_s = tan(phi)
    (section 4 of Feng et al. 2022), with phi known to about a degree.

    Parameters
    ----------
    lower_deg, upper_deg : float
        Bounds of the angle [deg], ``0 <= lower_deg < upper_deg < 90``.

    Notes
    -----
    chaospy has no tangent transform, so :meth:`to_chaospy` builds a
    ``chaospy.UserDistribution`` from the closed-form cdf, pdf and ppf, with raw
    moments E[tan^k(phi)] by adaptive quadrature (``scipy.integrate.quad``).
    """

    kind: ClassVar[str] = "tan_uniform"
    lower_deg: float
    upper_deg: float

    def __post_init__(self) -> None:
        lo = _as_float(self, "lower_deg")
        hi = _as_float(self, "upper_deg")
        if not 0.0 <= lo < 90.0:
            raise ValueError(f"TanUniform.lower_deg: must be in [0, 90) deg, got {lo:g}")
        if not lo < hi < 90.0:
            raise ValueError(
                f"TanUniform.upper_deg: must be in ({lo:g}, 90) deg, got {hi:g}"
            )

    @property
    def _radians(self) -> tuple[float, float]:
        return math.radians(self.lower_deg), math.radians(self.upper_deg)

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        a, b = self._radians
        return np.tan(a + _check_unit(u) * (b - a))

    def to_chaospy(self) -> chaospy.Distribution:
        from scipy.integrate import quad

        a, b = self._radians

        def mom(k: ArrayLike) -> float:
            order = int(np.asarray(k).reshape(-1)[0])
            return quad(lambda p: math.tan(p) ** order, a, b, epsabs=0.0, epsrel=1e-13)[0] / (
                b - a
            )

        return chaospy.UserDistribution(
            cdf=lambda x: (np.arctan(x) - a) / (b - a),
            pdf=lambda x: 1.0 / ((b - a) * (1.0 + x * x)),
            lower=lambda: math.tan(a),
            upper=lambda: math.tan(b),
            ppf=lambda q: np.tan(a + q * (b - a)),
            mom=mom,
        )

    @property
    def mean(self) -> float:
        a, b = self._radians
        return math.log(math.cos(a) / math.cos(b)) / (b - a)

    @property
    def std(self) -> float:
        a, b = self._radians
        second = (math.tan(b) - math.tan(a)) / (b - a) - 1.0
        return math.sqrt(max(second - self.mean**2, 0.0))

    @property
    def support(self) -> tuple[float, float]:
        a, b = self._radians
        return (math.tan(a), math.tan(b))


@dataclass(frozen=True)
class LogNormal(Distribution):
    """Log-normal distribution: ln X ~ N(mu_log, sigma_log^2).

    Parameters
    ----------
    mu_log : float
        Mean of ln X [ln of the input's units].
    sigma_log : float
        Standard deviation of ln X, > 0 [-].
    """

    kind: ClassVar[str] = "log_normal"
    mu_log: float
    sigma_log: float

    def __post_init__(self) -> None:
        _as_float(self, "mu_log")
        if not _as_float(self, "sigma_log") > 0.0:
            raise ValueError(f"LogNormal.sigma_log: must be > 0, got {self.sigma_log:g}")

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        return np.exp(self.mu_log + self.sigma_log * special.ndtri(_check_unit(u)))

    def to_chaospy(self) -> chaospy.Distribution:
        return chaospy.LogNormal(mu=self.mu_log, sigma=self.sigma_log)

    @property
    def mean(self) -> float:
        return math.exp(self.mu_log + 0.5 * self.sigma_log**2)

    @property
    def std(self) -> float:
        s2 = self.sigma_log**2
        return math.sqrt(math.expm1(s2)) * math.exp(self.mu_log + 0.5 * s2)

    @property
    def support(self) -> tuple[float, float]:
        return (0.0, math.inf)


_KINDS: dict[str, type[Distribution]] = {
    c.kind: c for c in (Uniform, Normal, TruncatedNormal, LogUniform, LogNormal, TanUniform)
}


@dataclass(frozen=True)
class UncertainInput:
    """One uncertain model input.

    Parameters
    ----------
    name : str
        Identifier used as the ``parameter`` coordinate (e.g. ``"mu_s"``).
    units : str
        UDUNITS string of the physical value (``"1"`` if dimensionless).
    nominal : float
        Nominal (deterministic) value, inside the distribution's support
        [units].
    distribution : Distribution
        Marginal distribution; inputs are mutually independent.
    long_name : str
        Human-readable description.
    """

    name: str
    units: str
    nominal: float
    distribution: Distribution
    long_name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(
                f"UncertainInput.name: must be an identifier string, got {self.name!r}"
            )
        if not isinstance(self.units, str):
            raise ValueError(f"{self.name}.units: must be a string, got {self.units!r}")
        if not isinstance(self.long_name, str):
            raise ValueError(f"{self.name}.long_name: must be a string, got {self.long_name!r}")
        if not isinstance(self.distribution, Distribution):
            raise ValueError(
                f"{self.name}.distribution: must be a Distribution, got {self.distribution!r}"
            )
        nominal = _finite(self.name, "nominal", self.nominal)
        object.__setattr__(self, "nominal", nominal)
        lo, hi = self.distribution.support
        if not lo <= nominal <= hi:
            raise ValueError(
                f"{self.name}.nominal: must lie in the support [{lo:g}, {hi:g}] of "
                f"{self.distribution!r}, got {nominal:g}"
            )

    @classmethod
    def from_dict(cls, name: str, table: Mapping[str, Any]) -> UncertainInput:
        """Build an input from a TOML table.

        Parameters
        ----------
        name : str
            Input name (the TOML key, e.g. ``[inputs.mu_s]``).
        table : mapping
            Keys ``units``, ``nominal``, ``distribution`` (a distribution table,
            see :meth:`Distribution.from_dict`) and optionally ``long_name``.

        Returns
        -------
        UncertainInput
        """
        keys = ("units", "nominal", "distribution", "long_name")
        for key in table:
            if key not in keys:
                raise ValueError(f"{name}.{key}: unknown key; valid keys: {', '.join(keys)}")
        for key in keys[:3]:
            if key not in table:
                raise ValueError(
                    f"{name}.{key}: missing key; required: units, nominal, distribution"
                )
        try:
            dist = Distribution.from_dict(table["distribution"])
        except ValueError as err:
            raise ValueError(f"{name}.distribution.{err}") from None
        return cls(
            name=name,
            units=table["units"],
            nominal=table["nominal"],
            distribution=dist,
            long_name=table.get("long_name", ""),
        )


def check_inputs(inputs: Sequence[UncertainInput]) -> None:
    if len(inputs) == 0:
        raise ValueError("inputs: need at least one UncertainInput")
    for item in inputs:
        if not isinstance(item, UncertainInput):
            raise ValueError(f"inputs: expected UncertainInput objects, got {item!r}")
    names = [i.name for i in inputs]
    if len(set(names)) != len(names):
        raise ValueError(f"inputs: parameter names must be unique, got {names}")


def from_unit_hypercube(inputs: Sequence[UncertainInput], u: ArrayLike) -> NDArray[np.float64]:
    """Map unit-hypercube points to physical values column by column with each ``ppf``.

    Parameters
    ----------
    inputs : sequence of UncertainInput
        One per column.
    u : array_like, shape (sample, parameter)
        Points in [0, 1]^k [-].

    Returns
    -------
    ndarray, shape (sample, parameter)
        Physical values [units of each input].
    """
    check_inputs(inputs)
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != len(inputs):
        raise ValueError(f"u: expected shape (sample, {len(inputs)}), got {u.shape}")
    return np.column_stack([inp.distribution.ppf(u[:, j]) for j, inp in enumerate(inputs)])


def to_salib_problem(inputs: Sequence[UncertainInput]) -> dict[str, Any]:
    """SALib problem dictionary on the unit hypercube.

    The bounds are always [0, 1]: SALib designs are mapped to physical values
    by :func:`from_unit_hypercube`; SALib's ``dists`` key is deliberately not
    used. SALib's analysers only need ``num_vars`` and ``names``.

    Parameters
    ----------
    inputs : sequence of UncertainInput

    Returns
    -------
    dict
        ``{"num_vars": k, "names": [...], "bounds": [[0, 1]] * k}``.
    """
    check_inputs(inputs)
    return {
        "num_vars": len(inputs),
        "names": [i.name for i in inputs],
        "bounds": [[0.0, 1.0] for _ in inputs],
    }


def to_chaospy_joint(inputs: Sequence[UncertainInput]) -> chaospy.Distribution:
    """Joint chaospy distribution of independent inputs, in the order given.

    Parameters
    ----------
    inputs : sequence of UncertainInput

    Returns
    -------
    chaospy.J
        Variable ``q{j}`` of chaospy polynomials is column ``j`` of the
        (sample, parameter) designs.
    """
    check_inputs(inputs)
    return chaospy.J(*[i.distribution.to_chaospy() for i in inputs])
