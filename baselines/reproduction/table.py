"""The markdown summary of a reproduction (results.md)."""

from __future__ import annotations

from typing import Any

DIVERGED_NOTE = (
    "numerically diverged: the simulator flagged the state as non-finite or absurd "
    "(|position| > 1e5 m, |speed| > 1e4 m/s or |wheel speed| > 1e4 rad/s; `BatchSim.diverged`, "
    "docs/physics.md) and froze it."
)
"""The footnote under paper B's table: what its "numerically diverged" column means."""


def _spin_out_note(results: dict[str, Any]) -> str | None:
    """B3's footnote: a large d_P that is physics (a spin-out), not a numerical divergence."""
    b3 = results.get("B3")
    if b3 is None or b3["diverged"] or b3["metrics"]["peak"] <= 2.0:
        return None  # absent, really diverged, or the formation held
    return (
        f"B3's d_P (max {b3['metrics']['peak']:.1f} m) is a physical spin-out, not a numerical "
        "divergence: at μ = 0.3 the slip-unaware leader asks for more lateral force than the "
        "ground gives at the corner, loses traction and the formation breaks, while the "
        "integration stays finite."
    )


def _b_table(results: dict[str, Any]) -> list[str]:
    lines = [
        "## Paper B (B1–B4)",
        "",
        "| id | set-up | corner peak d_P (m) at t (s), 4–10 s | max d_P (m) | d_P(15) (m) | "
        "d_P(20) (m) | d_P(25) (m) | numerically diverged¹ | criterion |",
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
            f"{m['at_20s']:.4f} | {m['at_25s']:.4f} | {'yes' if r['diverged'] else 'no'} | "
            f"{passed}: {verdict.get('condition', '')} |"
        )
    lines += ["", f"¹ {DIVERGED_NOTE}", ""]
    spin_out = _spin_out_note(results)
    return lines + ([spin_out, ""] if spin_out else [])


def markdown(results: dict[str, Any]) -> str:
    """results.md: paper B's table (with its footnotes), paper A's section, the wall time."""
    lines = ["# Reproduction results", ""]
    if "B1" in results:
        lines += _b_table(results)
    if "A1" in results:
        from baselines.reproduction import paper_a

        lines += paper_a.markdown(results)
    if "wall_seconds" in results:
        lines.append(f"Wall time: {results['wall_seconds']:.1f} s.")
    return "\n".join(lines) + "\n"
