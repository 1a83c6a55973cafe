"""Figures of the paper-A reproduction (matplotlib ``Figure`` objects, no pyplot state; PNG).

:func:`paper_a_figures` builds every figure of a :func:`~baselines.reproduction.paper_a.run_paper_a`
result (file name → ``Figure``); :func:`plot_paper_a` writes them. Followers are numbered within
their experiment (follower 1, 2, 3), whatever their robot index in the merged simulation. The
followers' colours are C0, C1, C2 and their line widths shrink from follower 1 to follower 3, so
curves that coincide (case 1's followers share one desired slot) stay visible as nested lines.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from baselines.reproduction.paper_a import A3_VARIANTS

COLOURS = ("C0", "C1", "C2", "C3", "C4", "C5")
WIDTHS = (2.8, 1.9, 1.3)
"""Line width of follower 1, 2, 3 (drawn in that order: the thinner on top)."""
DASHES = ("-", "--", ":")
"""Trajectory line style of follower 1, 2, 3."""
INPUT_BOUNDS = (3.0, 4.0)
"""|v_F| ≤ 3 m/s, |ω_F| ≤ 4 rad/s: the followers' command bounds (dashed lines)."""
MERGED = 0.05
"""The inset of a shared-slot trajectory ends once the followers' spread is below this share of
its initial value."""
VARIANT_TITLES = {
    "itvsmc": "ITVSMC",
    "smc": "SMC",
    "itvsmc_disturbed": "ITVSMC, disturbed",
    "smc_disturbed": "SMC, disturbed",
}
DISTURBANCE = "with 0.1 sin(2t) on v_F and ω_F"
STYLE = {
    "font.size": 10,
    "axes.titlesize": 10,
    "axes.labelsize": 10,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "legend.fontsize": 9,
    "figure.titlesize": 11,
}
DPI = 110


# --- helpers ----------------------------------------------------------------------------------
@contextmanager
def _style() -> Iterator[None]:
    import matplotlib

    with matplotlib.rc_context(STYLE):
        yield


def follower_label(j: int) -> str:
    """The legend label of the experiment's ``j``-th follower (0-based): "follower j+1"."""
    return f"follower {j + 1}"


def _colour(j: int) -> str:
    return COLOURS[j % len(COLOURS)]


def _width(j: int) -> float:
    return WIDTHS[min(j, len(WIDTHS) - 1)]


def _figure(rows: int, columns: int, title: str, size: tuple[float, float], **shared: Any):
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False, **shared)
    figure.suptitle(title)
    return figure, axes


def _title(name: str, run: dict[str, Any], what: str) -> str:
    """Two lines: the experiment, then what the figure shows (they fit the figure's width)."""
    return f"{name}: {run['controller'].upper()} on {run['scenario']}\n{what}"


def _thin(run: dict[str, Any], key: str, limit: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """(t, values (F, T')) with at most ``limit`` points per line (plotting only)."""
    t = np.asarray(run["t"])
    values = np.asarray(run[key], dtype=float)
    stride = max(1, t.size // limit)
    return t[::stride], values[:, ::stride]


def _lines(ax, run, key, ylabel, *, style="-", log=False, scale=None) -> None:
    """One line per follower of ``run[key]`` against t (|·| on a log axis; divided by
    ``scale`` per follower)."""
    t, values = _thin(run, key)
    if scale is not None:
        values = values / np.asarray(scale, dtype=float)[:, None]
    for j, line in enumerate(values):
        data = np.abs(line) if log else line
        ax.plot(t, data, ls=style, color=_colour(j), lw=_width(j), label=follower_label(j))
    if log:
        ax.set_yscale("log")
    ax.set(xlabel="t (s)", ylabel=ylabel)
    ax.grid(alpha=0.3)


def _follower_handles(count: int) -> list:
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], color=_colour(j), lw=_width(j), label=follower_label(j))
        for j in range(count)
    ]


def _style_handles(styles: Sequence[tuple[Any, str]], colour: str = "0.25") -> list:
    from matplotlib.lines import Line2D

    return [Line2D([], [], color=colour, ls=ls, lw=1.2, label=label) for ls, label in styles]


def _legend(figure, handles: list) -> None:
    """One legend for the whole figure, below the axes (never over the data); three columns
    on a narrow figure, six on a wide one."""
    columns = 6 if figure.get_figwidth() >= 10.0 else 3
    figure.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), columns))
    for ax in figure.axes:
        spec = ax.get_subplotspec()
        if spec is not None and not spec.is_last_row():
            ax.set_xlabel("")  # the axes share t: only the bottom row names it


# --- trajectories -----------------------------------------------------------------------------
def shared_slot(run: dict[str, Any]) -> tuple[float, float] | None:
    """(l_d m, ψ_d rad) when every follower of ``run`` has the same desired slot, else None."""
    from formation_env import presets

    try:
        scenario = presets.get(run["scenario"])
    except (ValueError, OSError):  # not a preset (nor a readable scenario file)
        return None
    slots = set(zip(scenario.desired_distance, scenario.desired_bearing, strict=True))
    return next(iter(slots)) if len(slots) == 1 and len(scenario.desired_distance) > 1 else None


def _draw_robots(ax, run: dict[str, Any], *, labels: bool = True) -> None:
    x, y = np.asarray(run["x"]), np.asarray(run["y"])
    ax.plot(run["path"]["x"], run["path"]["y"], color="0.6", ls="--", lw=1,
            label="reference" if labels else None)  # fmt: skip
    ax.plot(x[0], y[0], color="k", lw=1.5, label="leader" if labels else None)
    for j in range(x.shape[0] - 1):
        ax.plot(x[j + 1], y[j + 1], color=_colour(j), lw=_width(j), ls=DASHES[j % len(DASHES)],
                label=follower_label(j) if labels else None)  # fmt: skip
        ax.plot(x[j + 1, 0], y[j + 1, 0], "o", color=_colour(j), ms=5, mec="k", mew=0.5)
    ax.plot(x[0, 0], y[0, 0], "ks", ms=4, label="start" if labels else None)


def merge_time(run: dict[str, Any]) -> float:
    """The time after which the followers' spread (largest distance between two followers)
    stays below :data:`MERGED` of its initial value (the run's end if it never does)."""
    t = np.asarray(run["trajectory_t"])
    points = np.stack([np.asarray(run["x"])[1:], np.asarray(run["y"])[1:]], axis=-1)
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1)  # (F, F, T)
    spread = gaps.max(axis=(0, 1))
    above = np.flatnonzero(spread > MERGED * spread[0])
    return float(t[min(above[-1] + 1, t.size - 1)]) if above.size else float(t[0])


def _inset(ax, run: dict[str, Any]) -> float:
    """A zoomed inset (lower right) of the first seconds, while the followers still differ;
    returns its end time."""
    end = merge_time(run)
    t = np.asarray(run["trajectory_t"])
    keep = t <= max(end, t[min(1, t.size - 1)])
    x, y = np.asarray(run["x"])[:, keep], np.asarray(run["y"])[:, keep]
    inset = ax.inset_axes((0.6, 0.1, 0.38, 0.42))
    _draw_robots(inset, run, labels=False)
    pad = 0.05 * max(np.ptp(x), np.ptp(y), 1.0)
    inset.set(xlim=(x.min() - pad, x.max() + pad), ylim=(y.min() - pad, y.max() + pad))
    inset.set_aspect("equal", adjustable="box")
    inset.set_title(f"first {end:.0f} s", fontsize=9)
    inset.tick_params(labelsize=8)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")
    return end


def slot_note(slot: tuple[float, float]) -> str:
    """The note on a figure whose followers share the desired slot ``slot``."""
    return f"all followers share one desired slot (l_d, ψ_d) = ({slot[0]:g} m, {slot[1]:g} rad)"


def _trajectories(
    ax, run: dict[str, Any], title: str, *, legend: bool = True, note: bool = True
) -> None:
    """The robots' paths on ``ax``; with a shared desired slot, a zoomed inset of the first
    seconds and (``note``) the note saying so in the title."""
    _draw_robots(ax, run)
    slot = shared_slot(run)
    if slot is not None:
        end = _inset(ax, run)
        merged = f"paths merge after ≈ {end:.0f} s"
        title += f"\n{slot_note(slot)}: their {merged}" if note else f": {merged}"
    ax.set(title=title, xlabel="x (m)", ylabel="y (m)", aspect="equal")
    if legend:
        ax.legend(loc="upper left")


# --- A1, A2 -----------------------------------------------------------------------------------
def _trajectory_figure(name: str, run: dict[str, Any]):
    title = f"{name}: {run['controller'].upper()} on {run['scenario']}: leader path and robots"
    figure, axes = _figure(1, 1, title, (9.0, 6.0))
    _trajectories(axes[0, 0], run, "axle centres; dots: follower starts, square: leader start")
    return figure


def _errors_figure(name: str, run: dict[str, Any]):
    figure, axes = _figure(3, 1, _title(name, run, "formation errors"), (7.0, 8.6), sharex=True)
    _lines(axes[0, 0], run, "e1", "e1 = l − l_d (m)")
    _lines(axes[1, 0], run, "e2", "e2 = ψ − ψ_d (rad)")
    _lines(axes[2, 0], run, "e1", "|e1| (m), |e2| (rad)", log=True)
    _lines(axes[2, 0], run, "e2", "|e1| (m), |e2| (rad)", log=True, style=":")
    count = len(run["followers"])
    styles = (("-", "bottom: |e1| (m)"), (":", "bottom: |e2| (rad)"))
    _legend(figure, _follower_handles(count) + _style_handles(styles))
    return figure


def _layer(ax, phi: Sequence[float]) -> None:
    """±Φ of each follower (dashed, in its colour; one grey pair when they are all equal)."""
    equal = np.allclose(phi, phi[0])
    for j, value in enumerate(phi[:1] if equal else phi):
        for sign in (-1, 1):
            ax.axhline(sign * value, color="0.25" if equal else _colour(j), ls="--", lw=0.8)


def _sliding_figure(name: str, run: dict[str, Any]):
    what = "sliding variables: s1 from e1 (m), s2 from e2 (rad)"
    figure, axes = _figure(2, 2, _title(name, run, what), (11.0, 6.2), sharex=True)
    params = run["parameters"]
    units = {1: "m", 2: "rad"}
    for channel in (1, 2):
        top, bottom = axes[0, channel - 1], axes[1, channel - 1]
        _lines(top, run, f"s{channel}", f"s{channel} ({units[channel]})")
        _layer(top, params[f"Phi{channel}"])
        _lines(bottom, run, f"s{channel}", f"|s{channel}| / Φ{channel} (log)", log=True,
               scale=params[f"Phi{channel}"])  # fmt: skip
        bottom.axhline(1.0, color="0.4", ls="-.", lw=0.9)
    styles = (("--", "±Φ: boundary layer (top)"), ("-.", "|s|/Φ = 1: layer edge (bottom)"))
    _legend(figure, _follower_handles(len(run["followers"])) + _style_handles(styles))
    return figure


def _inputs(axes, run: dict[str, Any], names: tuple[str, str] = ("v_F", "ω_F")) -> None:
    channels = (
        ("v_cmd", "v", f"{names[0]} (m/s)", INPUT_BOUNDS[0]),
        ("omega_cmd", "omega", f"{names[1]} (rad/s)", INPUT_BOUNDS[1]),
    )
    for ax, (raw, clipped, label, bound) in zip(axes, channels, strict=True):
        _lines(ax, run, raw, label)
        _lines(ax, run, clipped, label, style=":")
        for sign in (-1, 1):
            ax.axhline(sign * bound, color="0.5", ls="--", lw=0.8)


def _input_styles() -> list:
    styles = (("-", "before the clip"), (":", "after the clip"))
    bound = (("--", "bounds ±3 m/s, ±4 rad/s"),)
    return _style_handles(styles) + _style_handles(bound, colour="0.5")


def _inputs_figure(name: str, run: dict[str, Any]):
    what = "control inputs (solid: before the clip, dotted: after)"
    figure, axes = _figure(2, 1, _title(name, run, what), (7.0, 6.2), sharex=True)
    _inputs(axes[:, 0], run)
    _legend(figure, _follower_handles(len(run["followers"])) + _input_styles())
    return figure


def run_figures(name: str, run: dict[str, Any]) -> dict[str, Any]:
    """A1's or A2's figures: ``{name}_trajectories/errors/sliding/inputs.png`` → Figure."""
    return {f"{name}_{kind}.png": figure(name, run) for kind, figure in _RUN_FIGURES.items()}


# --- A3 ---------------------------------------------------------------------------------------
_COLUMNS = (("itvsmc", "smc"), ("itvsmc_disturbed", "smc_disturbed"))
_HEADINGS = ("without disturbance", DISTURBANCE)


def _law_styles() -> list:
    return _style_handles((("-", "ITVSMC"), ("--", "SMC")))


def _a3_trajectories(a3: dict[str, Any]):
    slot = shared_slot(a3["itvsmc"])
    note = f"; {slot_note(slot)}" if slot is not None else ""
    title = f"A3: trajectories, axle centres (case 1{note}; dots: follower starts)"
    figure, axes = _figure(2, 2, title, (14.0, 8.6))
    for ax, variant in zip(axes.ravel(), A3_VARIANTS, strict=True):
        _trajectories(ax, a3[variant], VARIANT_TITLES[variant], legend=ax is axes[0, 0],
                      note=False)  # fmt: skip
    return figure


def _a3_errors(a3: dict[str, Any]):
    figure, axes = _figure(3, 2, "A3: errors, ITVSMC (solid) vs SMC (dashed)", (12.0, 9.0),
                           sharex=True)  # fmt: skip
    for c, (itvsmc, smc) in enumerate(_COLUMNS):
        for run, style in ((a3[itvsmc], "-"), (a3[smc], "--")):
            _lines(axes[0, c], run, "e1", "e1 = l − l_d (m)", style=style)
            _lines(axes[1, c], run, "e2", "e2 = ψ − ψ_d (rad)", style=style)
            _lines(axes[2, c], run, "e1", "|e1| (m)", style=style, log=True)
        axes[0, c].set_title(_HEADINGS[c])
    _legend(figure, _follower_handles(len(a3["itvsmc"]["followers"])) + _law_styles())
    return figure


def _a3_sliding(a3: dict[str, Any]):
    title = "A3: |s| / Φ (log), ITVSMC (solid) vs SMC (dashed); 1 = boundary-layer edge"
    figure, axes = _figure(2, 2, title, (12.0, 6.6), sharex=True)
    for c, (itvsmc, smc) in enumerate(_COLUMNS):
        for run, style in ((a3[itvsmc], "-"), (a3[smc], "--")):
            for channel in (1, 2):
                _lines(axes[channel - 1, c], run, f"s{channel}", f"|s{channel}| / Φ{channel}",
                       style=style, log=True, scale=run["parameters"][f"Phi{channel}"])  # fmt: skip
                axes[channel - 1, c].axhline(1.0, color="0.3", ls="-.", lw=0.9)
        axes[0, c].set_title(_HEADINGS[c])
    edge = _style_handles((("-.", "|s|/Φ = 1"),), colour="0.3")
    _legend(figure, _follower_handles(len(a3["itvsmc"]["followers"])) + _law_styles() + edge)
    return figure


def _a3_inputs(a3: dict[str, Any]):
    title = "A3: control inputs (solid: before the clip, dotted: after)"
    figure, axes = _figure(4, 2, title, (12.0, 11.0), sharex=True, sharey="col")
    for row, variant in enumerate(A3_VARIANTS):
        _inputs(axes[row], a3[variant])
        for ax, channel in zip(axes[row], ("forward speed", "turn rate"), strict=True):
            ax.set_title(f"{VARIANT_TITLES[variant]}: {channel}")
    for ax in axes[:-1].ravel():
        ax.set_xlabel("")
    _legend(figure, _follower_handles(len(a3["itvsmc"]["followers"])) + _input_styles())
    return figure


def a3_figures(a3: dict[str, Any]) -> dict[str, Any]:
    """A3's figures: ``A3_trajectories/errors/sliding/inputs.png`` → Figure."""
    return {f"A3_{kind}.png": figure(a3) for kind, figure in _A3_FIGURES.items()}


# --- the entry points -------------------------------------------------------------------------
_RUN_FIGURES = {
    "trajectories": _trajectory_figure,
    "errors": _errors_figure,
    "sliding": _sliding_figure,
    "inputs": _inputs_figure,
}
_A3_FIGURES = {
    "trajectories": _a3_trajectories,
    "errors": _a3_errors,
    "sliding": _a3_sliding,
    "inputs": _a3_inputs,
}


def figure_names(results: dict[str, Any]) -> list[str]:
    """The file names :func:`plot_paper_a` writes for ``results``, in its order."""
    names = [f"{name}_{kind}.png" for name in ("A1", "A2") if name in results
             for kind in _RUN_FIGURES]  # fmt: skip
    return names + [f"A3_{kind}.png" for kind in _A3_FIGURES if "A3" in results]


def draw(file_name: str, results: dict[str, Any]):
    """The figure ``file_name`` (one of :func:`figure_names`) of ``results`` (a ``Figure``)."""
    name, kind = file_name.removesuffix(".png").split("_", 1)
    with _style():
        if name == "A3":
            return _A3_FIGURES[kind](results["A3"])
        return _RUN_FIGURES[kind](name, results[name])


def paper_a_figures(results: dict[str, Any]) -> dict[str, Any]:
    """Every figure of a :func:`run_paper_a` result, file name → matplotlib ``Figure``
    (experiments missing from ``results`` are skipped)."""
    return {name: draw(name, results) for name in figure_names(results)}


def plot_paper_a(
    results: dict[str, Any], out_dir: str | FilePath, names: Sequence[str] | None = None
) -> list[str]:
    """PNG figures (matplotlib, no pyplot state) of a :func:`run_paper_a` result.

    Writes ``A1_*`` and ``A2_*`` (trajectories, errors, sliding, inputs) and ``A3_*``
    (trajectories, errors, sliding, inputs of the four variants) into ``out_dir`` (created if
    missing), or only the file ``names`` given (the reproduction runner draws them in its
    worker processes); returns the paths written. Experiments missing from ``results`` are
    skipped.
    """
    out = FilePath(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[str] = []
    for name in figure_names(results) if names is None else names:
        figure = draw(name, results)
        path = out / name
        with _style():
            figure.savefig(path, dpi=DPI)
        written.append(str(path))
    return written


__all__ = [
    "a3_figures",
    "draw",
    "figure_names",
    "follower_label",
    "merge_time",
    "paper_a_figures",
    "plot_paper_a",
    "run_figures",
    "shared_slot",
    "slot_note",
]
