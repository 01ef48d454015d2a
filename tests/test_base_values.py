"""The one rule for a number in a study file and the one provenance builder (_base)."""

from __future__ import annotations

import hashlib
import math
from importlib.metadata import version

import pytest

from auger_uq import __version__
from auger_uq._base.provenance import PROVENANCE_PACKAGES, package_versions, provenance_attrs
from auger_uq._base.values import in_range, is_number, is_subnormal


@pytest.mark.parametrize(("value", "expected"), [
    (1, True), (0, True), (-2.5, True), (1e308, True), (2.3e-308, True), (-1e-300, True),
    (float(2**1023), True), (2**1024 - 1, False),  # beyond the float range: no OverflowError
    (10**400, False), (-(10**400), False), (1e-320, False), (5e-324, False),
    (math.inf, False), (-math.inf, False), (math.nan, False),
    (True, False), (False, False), ("1", False), (None, False), ([1.0], False),
])
def test_is_number(value, expected):
    assert is_number(value) is expected


def test_subnormal_is_below_the_smallest_normal_float():
    assert is_subnormal(2.2250738585072014e-308 / 2) and is_subnormal(-5e-324)
    assert not is_subnormal(2.2250738585072014e-308) and not is_subnormal(0.0)


def test_in_range_is_closed_and_refuses_nan():
    ok = in_range(1.0, 2.0)
    assert [ok(v) for v in (0.999, 1.0, 1.5, 2.0, 2.001, math.nan)] == [
        False, True, True, True, False, False]


def test_provenance_attributes_in_their_order():
    text = "[study]\nname = 'x'\n"
    attrs = provenance_attrs(title="t", source="s", history="h", study_text=text, seed=3,
                             details={"target": "T"}, packages=("numpy", "xarray"))
    assert list(attrs) == ["Conventions", "title", "source", "history", "study_text",
                           "study_sha256", "seed", "target", "auger_uq_version",
                           "numpy_version", "xarray_version"]
    assert attrs["study_sha256"] == hashlib.sha256(text.encode("utf-8")).hexdigest()
    assert attrs["Conventions"] == "CF-1.10" and attrs["seed"] == 3
    assert attrs["auger_uq_version"] == __version__
    assert attrs["numpy_version"] == version("numpy")
    given = provenance_attrs(title="t", source="s", history="h", study_text=text, seed=3,
                             study_sha256="abc")
    assert given["study_sha256"] == "abc"
    assert {k: given[k] for k in package_versions()} == {
        f"{p.lower()}_version": version(p) for p in PROVENANCE_PACKAGES}
