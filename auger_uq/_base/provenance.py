"""Provenance of a dataset: the CF global attributes every study's dataset records.

One builder, :func:`provenance_attrs`, for every layer that writes a dataset (the UQ
engine, the study kinds through :func:`auger_uq.spec.derived.provenance_attrs`, the
calibration): where the data came from (the study file's text and hash, the seed),
what made it (auger_uq's version and those of the packages it ran on), in the
attribute names of the CF conventions (``Conventions``, ``title``, ``source``,
``history``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from importlib.metadata import version
from typing import Any

from auger_uq import __version__

CONVENTIONS = "CF-1.10"
"""The CF version the datasets follow (global ``Conventions``)."""

PROVENANCE_PACKAGES: tuple[str, ...] = ("numpy", "scipy", "SALib", "chaospy", "xarray", "netCDF4")
"""The packages whose versions every dataset records (besides auger_uq's own)."""


def package_versions(packages: tuple[str, ...] = PROVENANCE_PACKAGES) -> dict[str, str]:
    """``{"numpy_version": "2.4.6", ...}``: the installed versions, as dataset attributes."""
    return {f"{package.lower()}_version": version(package) for package in packages}


def provenance_attrs(*, title: str, source: str, history: str, study_text: str, seed: int,
                     study_sha256: str | None = None, details: Mapping[str, Any] | None = None,
                     packages: tuple[str, ...] = PROVENANCE_PACKAGES) -> dict[str, Any]:
    """The global attributes of a dataset's provenance, in one fixed order.

    Parameters
    ----------
    title, source, history : str
        The CF global attributes of those names.
    study_text : str
        Full text of the study file.
    seed : int
        The study's seed.
    study_sha256 : str, optional
        Hash of the study file; default: the SHA-256 of ``study_text`` in UTF-8.
    details : mapping, optional
        Further attributes of the run, placed after ``seed`` and before the versions.
    packages : tuple of str
        Packages whose installed versions are recorded (``<name>_version``).

    Returns
    -------
    dict
        ``Conventions``, ``title``, ``source``, ``history``, ``study_text``,
        ``study_sha256``, ``seed``, the ``details``, ``auger_uq_version`` and
        ``<package>_version`` per package.
    """
    sha = (hashlib.sha256(study_text.encode("utf-8")).hexdigest()
           if study_sha256 is None else study_sha256)
    return {"Conventions": CONVENTIONS, "title": title, "source": source, "history": history,
            "study_text": study_text, "study_sha256": sha, "seed": int(seed),
            **(details or {}), "auger_uq_version": __version__, **package_versions(packages)}
