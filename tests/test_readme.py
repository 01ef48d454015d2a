"""The README's examples work as printed (issue 20 item 9)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from auger_uq.spec.study_file import load_study

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_readme_opens_with_the_two_commands():
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)
    assert blocks[0].strip().endswith("auger-uq run studies/quick.toml")
    assert blocks[1].strip().endswith(".venv/bin/python -m pytest -q")
    assert blocks[1].strip() in (ROOT / ".ci" / "run").read_text()


def test_the_run_uq_example_gives_the_indices_it_states():
    """a + 2 b with a, b uniform on [0, 1]: S1 = 1/5 and 4/5 exactly."""
    code = next(b for b in re.findall(r"```python\n(.*?)```", README, re.S) if "run_uq(" in b)
    scope: dict = {}
    exec(code, scope)  # noqa: S102 (the README's own example)
    s1 = scope["ds"].S1.sel(uq_method="sobol", with_noise=False).values
    np.testing.assert_allclose(s1, [[0.2, 0.8], [0.2, 0.8]], atol=0.01)
    assert "0.2 and 0.8" in code


def test_the_own_soil_study_is_valid_and_on_the_moon():
    config = load_study(ROOT / "studies" / "my_soil_moon.toml")
    assert config.kind == "uq" and config.model.gravity == 1.62
    assert config.user_soil is not None
    assert "studies/my_soil_moon.toml" in README
