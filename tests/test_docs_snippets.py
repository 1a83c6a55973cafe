"""Every Python example of the README and docs/ runs as written (in a scratch folder) and
prints what its page says. A new example must be added here: the test fails on one it does not
know. (docs/extending.md's examples have their own, stricter test.)"""

import contextlib
import io
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OWN_TEST = {"docs/extending.md"}  # tests/test_docs_extending.py
EXPECTED = {
    ("README.md", 0): r"^d_P at 25 s: 0\.01\d m$",  # B4's final shape distance
    ("README.md", 1): r"^$",
    ("docs/environment.md", 0): r"^[0-3] -?\d+\.\d+$",  # termination code, a reward term
    ("docs/paths.md", 0): r"^\[ 0\.5 -2\. \] \(500, 2\) True$",
    ("docs/rendering.md", 0): r"^100 \(600, 600, 3\) uint8$",
    ("docs/scenarios.md", 0): r"^$",
}


def _blocks():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for page in pages:
        name = str(page.relative_to(ROOT))
        if name in OWN_TEST:
            continue
        for i, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), re.S)):
            yield name, i, block


def test_every_example_is_known_here():
    assert {(name, i) for name, i, _ in _blocks()} == set(EXPECTED)


@pytest.mark.parametrize("name, index, block", list(_blocks()), ids=lambda v: str(v)[:24])
def test_example_runs_and_prints_what_its_page_says(name, index, block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(block, f"{name}[{index}]", "exec"), {"__name__": "__snippet__"})
    assert re.match(EXPECTED[(name, index)], printed.getvalue().strip()), printed.getvalue()


def _pages():
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_docs_stand_alone():
    """No page cites the project's private spec or its issue tracker, and every relative link
    (and image) resolves to a file of the repository."""
    for page in _pages():
        text = page.read_text()
        assert "SPEC" not in text and not re.search(r"\bissues?\b", text), page.name
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            assert (page.parent / target).resolve().exists(), f"{page.name}: {target}"
