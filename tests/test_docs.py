"""The examples in the docstrings and the README run and give what they say."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

import deadlock_cbf.controller
import deadlock_cbf.params
import deadlock_cbf.safety_filter

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.parametrize("module", [deadlock_cbf.controller, deadlock_cbf.params, deadlock_cbf.safety_filter])
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.failed == 0 and result.attempted > 0


def test_readme_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


def test_readme_parameter_table_is_generated():
    from deadlock_cbf.cli import parameter_table

    text = README.read_text()
    table = text.split("<!-- parameter-table:start -->\n")[1].split("\n<!-- parameter-table:end -->")[0]
    assert table == parameter_table(), "README table out of date: deadlock-cbf params --markdown"


def test_parameters_of_another_formulation_are_refused():
    from deadlock_cbf import InvalidParameterError, Params, preset

    with pytest.raises(InvalidParameterError, match="theta_max"):
        Params(formulation="paper", theta_max=1.0)
    with pytest.raises(InvalidParameterError, match="phi"):
        Params(phi=5.0)
    with pytest.raises(InvalidParameterError, match="rotation_center"):
        preset("roundabout").replace(rotation_center=[1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="theta0"):
        preset("paper").replace(formulation="roundabout")  # carries the paper's θ₀ = π/2
    assert preset("paper").replace(formulation="roundabout", theta0=0.0, phi=0.0).formulation == "roundabout"
