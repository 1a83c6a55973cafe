"""The markdown summary of a reproduction (results.md)."""

from __future__ import annotations

from typing import Any


def _b_table(results: dict[str, Any]) -> list[str]:
    lines = [
        "## Paper B (B1–B4)",
        "",
        "| id | set-up | corner peak d_P (m) at t (s), 4–10 s | max d_P (m) | d_P(15) | "
        "d_P(20) | d_P(25) | diverged | criterion |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    checks = results.get("checks_b", {})
    for key in ("B1", "B2", "B3", "B4"):
        if key not in results:
            continue
        r, m = results[key], results[key]["metrics"]
        verdict = checks.get(key, {})
        passed = {True: "pass", False: "FAIL"}.get(verdict.get("passed"), "-")
        lines.append(
            f"| {key} | {r['title']} (`{r['leader']}` + `{r['followers']}`) | "
            f"{m['corner_peak']:.3f} at {m['corner_peak_time']:.2f} | {m['peak']:.3f} | "
            f"{m['at_15s']:.4f} | "
            f"{m['at_20s']:.4f} | {m['at_25s']:.4f} | {r['diverged']} | {passed}: "
            f"{verdict.get('condition', '')} |"
        )
    return lines + [""]


def markdown(results: dict[str, Any]) -> str:
    lines = ["# Reproduction results", ""]
    if "B1" in results:
        lines += _b_table(results)
    if "A1" in results:
        from baselines.reproduction import paper_a

        lines += paper_a.markdown(results)
    if "wall_seconds" in results:
        lines.append(f"Wall time: {results['wall_seconds']:.1f} s.")
    return "\n".join(lines) + "\n"
