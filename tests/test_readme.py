"""The README's Python examples run (docs that run)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_python_examples():
    assert len(_blocks()) >= 2


@pytest.mark.slow
@pytest.mark.parametrize("index", range(2))
def test_readme_example_runs(index):
    exec(compile(_blocks()[index], f"README.md[{index}]", "exec"), {})
