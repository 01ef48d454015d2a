"""The sensitivity indices a UQ study estimates: one table, from which the rest follows.

The engine keeps each index's estimates at its position in :data:`INDICES` (arrays of
shape ``(len(INDICES), ...)``); the dataset schema (:mod:`auger_uq.uq.dataset`), the
variables' comments, the reports, the CSV export and the figures all loop over this table,
and the direct estimator calls the estimator each row names (its term of the all-subset
estimator, SALib's estimator where nothing is excluded). A new index is one row here, plus
its term in :func:`auger_uq.uq.dependent.subset_indices` where it needs a new one.

References
----------
Kucherenko, S., Tarantola, S. & Annoni, P. (2012). Estimation of global sensitivity
indices for models with dependent variables. Comput. Phys. Commun. 183, 937-946.
Owen, A. B. (2014). Sobol' indices and Shapley value. SIAM/ASA J. UQ 2, 245-251.
Song, E., Nelson, B. L. & Staum, J. (2016). Shapley effects for global sensitivity analysis:
theory and computation. SIAM/ASA J. UQ 4, 1060-1083.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["INDEX_NAMES", "INDICES", "SensitivityIndex", "position"]


@dataclass(frozen=True)
class SensitivityIndex:
    """One sensitivity index of the study's output.

    Parameters
    ----------
    name : str
        Its dataset variable (``S1``); ``NAME_conf``, ``NAME_unreliable``, ``NAME_plain``,
        ``NAME_plain_conf`` and ``NAME_cv_coefficient`` go with it.
    long_name : str
        CF ``long_name`` of the variable.
    comment_target : str
        What it estimates; followed by the target's description when ``names_target``.
    comment_box : str
        What is added where nothing is excluded (the classical estimator used then).
    subset_term : str
        Its estimator on the all-subset pick-freeze design: the attribute of
        :class:`~auger_uq.uq.dependent.IndexEstimates` whose numerator it is (Kucherenko,
        Tarantola & Annoni 2012; Song, Nelson & Staum 2016).
    classical : str or None
        Where nothing is excluded, the estimator of :mod:`SALib.analyze.sobol` used instead
        (``first_order``, ``total_order``); None: the subset estimator everywhere.
    names_target : bool
        The comment ends with the study's target.
    """

    name: str
    long_name: str
    comment_target: str
    comment_box: str = ""
    subset_term: str = ""
    classical: str | None = None
    names_target: bool = True

    def comment(self, target: str, truncated: bool) -> str:
        """The variable's ``comment`` on a study's ``target`` (truncated or not)."""
        return (self.comment_target + (target if self.names_target else "")
                + ("" if truncated else self.comment_box))


INDICES: tuple[SensitivityIndex, ...] = (
    SensitivityIndex("S1", "full first-order Sobol' index of zeta on the study's target",
                     "full first-order index Var(E[zeta | X_i]) / Var(zeta) on ",
                     "; SALib (Saltelli 2010) on the Saltelli rows", "S1", "first_order"),
    SensitivityIndex("ST", "independent total Sobol' index of zeta on the study's target",
                     "independent total index E[Var(zeta | X_~i)] / Var(zeta) on ",
                     "; SALib (Jansen) on the Saltelli rows", "ST", "total_order"),
    SensitivityIndex("shapley", "Shapley effect of zeta on the study's target",
                     "Shapley effect (Owen 2014; Song et al. 2016), all permutations; sums "
                     "to 1 over parameter", subset_term="shapley", names_target=False),
)
"""The indices, in the order of the engine's arrays."""

INDEX_NAMES: tuple[str, ...] = tuple(i.name for i in INDICES)
"""``("S1", "ST", "shapley")``."""


def position(name: str) -> int:
    """The position of index ``name`` in the engine's arrays.

    Raises
    ------
    ValueError
        For a name not in :data:`INDEX_NAMES`, listing them.
    """
    if name not in INDEX_NAMES:
        raise ValueError(f"index: {name!r} is not one of {', '.join(INDEX_NAMES)}")
    return INDEX_NAMES.index(name)
