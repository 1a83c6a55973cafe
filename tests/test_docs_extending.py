"""docs/extending.md's examples run as written and print what the page says."""

import contextlib
import io
import re
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "extending.md"


def test_extending_examples_run_and_print_what_the_page_says():
    text = PAGE.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 2
    namespace: dict = {}
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        for i, block in enumerate(blocks):
            exec(compile(block, f"extending.md[{i}]", "exec"), namespace)
    promised = re.findall(r"^# (\(.*)$", blocks[0], flags=re.M)
    assert promised and printed.getvalue().splitlines() == promised
    env = namespace["env"]  # the second block's env, with the compiled reward term
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: [0.0, 0.0] for a in env.agents})
    assert infos["follower_0"]["reward_spin"] <= 0.0
