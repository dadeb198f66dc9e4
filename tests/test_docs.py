"""The examples in the docstrings and the README run and give what they say."""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

import deadlock_cbf.controller
import deadlock_cbf.params

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.parametrize("module", [deadlock_cbf.controller, deadlock_cbf.params])
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.failed == 0 and result.attempted > 0


def test_readme_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})
