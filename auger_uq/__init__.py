"""auger_uq: uncertainty quantification of auger sampling efficiency.

The deterministic model is the continuum model of Feng et al., "Granular
dynamics in auger sampling", J. Fluid Mech. 935, A26 (2022).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("auger_uq")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = ["__version__"]
