"""What the reproduction's figures and tables say to a reader: follower numbers, units, titles
that fit, legends off the data, the shared-slot note, the table headers and footnotes."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.reproduction import figures, figures_a, paper_a, table

pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def short_run():
    """All of paper A, 3 s of it (the figures' structure does not need 90 s)."""
    return paper_a.run_paper_a(steps=3000, record_every=50)


@pytest.fixture(scope="module")
def paper_a_figures(short_run):
    return figures_a.paper_a_figures(short_run)


def _labels(figure) -> list[str]:
    """Every legend entry of ``figure`` (figure legends and axes legends, insets included)."""
    legends = list(figure.legends)
    for ax in figure.axes:
        legends += [ax.get_legend()] + [child.get_legend() for child in ax.child_axes]
    return [text.get_text() for legend in legends if legend for text in legend.get_texts()]


def _renderer(figure):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return canvas.get_renderer()


def test_followers_are_numbered_within_their_experiment(short_run, paper_a_figures):
    assert short_run["A2"]["followers"] == [4, 5, 6]  # robots 4-6 of the merged simulation
    for name in ("A2_trajectories.png", "A2_errors.png", "A2_sliding.png", "A2_inputs.png"):
        labels = _labels(paper_a_figures[name])
        assert {"follower 1", "follower 2", "follower 3"} <= set(labels), name
        assert not any(label.startswith(("follower 4", "follower 5")) for label in labels), name


def test_titles_fit_inside_the_figure(paper_a_figures):
    for name, figure in paper_a_figures.items():
        renderer = _renderer(figure)
        width = figure.get_figwidth() * figure.dpi
        texts = [figure._suptitle] + [ax.title for ax in figure.axes]
        for text in texts:
            if text is None or not text.get_text():
                continue
            box = text.get_window_extent(renderer)
            assert box.x0 >= 0 and box.x1 <= width, (name, text.get_text())


@pytest.mark.parametrize("name", ["A1_inputs.png", "A1_sliding.png", "A3_errors.png",
                                  "A3_sliding.png", "A3_inputs.png"])  # fmt: skip
def test_multi_panel_figures_have_one_legend_off_the_axes(paper_a_figures, name):
    figure = paper_a_figures[name]
    assert len(figure.legends) == 1
    assert all(ax.get_legend() is None for ax in figure.axes)
    renderer = _renderer(figure)
    legend = figure.legends[0].get_window_extent(renderer)
    for ax in figure.axes:
        assert not legend.overlaps(ax.get_window_extent(renderer)), name


def test_a3_inputs_text_is_readable(paper_a_figures):
    figure = paper_a_figures["A3_inputs.png"]
    assert figure.get_figwidth() <= 14 and figure.get_figheight() >= 8  # not a 24-inch strip
    assert all(t.get_fontsize() >= 9 for t in figure.legends[0].get_texts())
    for ax in figure.axes:
        assert all(t.get_fontsize() >= 9 for t in ax.get_yticklabels())
        assert ax.get_ylabel().endswith(("(m/s)", "(rad/s)"))


def test_sliding_variables_carry_the_units_of_their_errors(paper_a_figures):
    for name in ("A1_sliding.png", "A2_sliding.png"):
        ylabels = [ax.get_ylabel() for ax in paper_a_figures[name].axes]
        assert "s1 (m)" in ylabels and "s2 (rad)" in ylabels, ylabels


def test_shared_slot_is_said_and_zoomed(short_run, paper_a_figures):
    assert figures_a.shared_slot(short_run["A1"]) == (3.0, 0.5)
    assert figures_a.shared_slot(short_run["A2"]) is None  # three different slots
    a1 = paper_a_figures["A1_trajectories.png"].axes[0]
    assert "share one desired slot (l_d, ψ_d) = (3 m, 0.5 rad)" in a1.get_title()
    assert len(a1.child_axes) == 1  # the zoomed inset of the first seconds
    assert not paper_a_figures["A2_trajectories.png"].axes[0].child_axes
    followers = [line for line in a1.get_lines() if line.get_label().startswith("follower")]
    assert len({line.get_linestyle() for line in followers}) == 3
    assert len({line.get_linewidth() for line in followers}) == 3
    assert "share one desired slot" in paper_a_figures["A3_trajectories.png"].get_suptitle()


def test_merge_time_is_when_the_followers_stop_differing():
    t = np.linspace(0.0, 10.0, 101)
    gap = np.exp(-t)  # the followers' spread, 1 m at t = 0
    run = {
        "trajectory_t": t.tolist(),
        "x": [t.tolist(), t.tolist(), (t + gap).tolist()],
        "y": [np.zeros_like(t).tolist()] * 3,
    }
    assert figures_a.merge_time(run) == pytest.approx(-np.log(figures_a.MERGED), abs=0.11)


def test_plot_paper_a_writes_the_same_files_through_paper_a(short_run, tmp_path):
    paths = paper_a.plot_paper_a(short_run, tmp_path)
    assert sorted(p.rsplit("/", 1)[1] for p in paths) == sorted(
        figures_a.paper_a_figures(short_run)
    )


def test_a3_table_has_human_headers_with_units(short_run):
    rows = short_run["A3"]["table"]
    assert "t_1e-3_e1" in rows[0]  # the rows (results.json) keep their keys
    header = paper_a.markdown_table(rows).splitlines()[0]
    assert r"time to \|e1\| < 1e-3 (s)" in header
    assert r"peak \|ω_cmd\| (rad/s)" in header and "RMS e1 (m)" in header
    assert "t_1e-3_e1" not in header and "peak_omega_cmd" not in header
    cells = header.replace(r"\|", "").strip("|").split("|")
    assert len(cells) == len(rows[0])


def _b_results(diverged: bool = False, peak: float = 36.458) -> dict:
    def experiment(title: str, value: float) -> dict:
        metrics = {"corner_peak": 0.4, "corner_peak_time": 5.0, "peak": value,
                   "at_15s": 0.02, "at_20s": 0.005, "at_25s": 0.001}  # fmt: skip
        return {"title": title, "leader": "leader_io", "followers": "lpsi_io",
                "diverged": False, "metrics": metrics}  # fmt: skip

    results = {key: experiment(f"set-up {key}", 0.7) for key in ("B1", "B2", "B4")}
    results["B3"] = experiment("mu = 0.3, slip-unaware laws", peak)
    results["B3"]["diverged"] = diverged
    return results


def test_paper_b_table_says_numerical_divergence_and_b3_spin_out():
    text = "\n".join(table._b_table(_b_results()))
    header = next(line for line in text.splitlines() if line.startswith("| id"))
    assert "numerically diverged" in header and "| diverged |" not in header
    assert "| no |" in text and "False" not in text
    assert "non-finite" in text  # the footnote says what the column means
    assert "B3's d_P (max 36.5 m) is a physical spin-out, not a numerical divergence" in text
    assert "loses traction" in text
    really = "\n".join(table._b_table(_b_results(diverged=True)))
    assert "| yes |" in really and "spin-out" not in really


def test_paper_b_distortion_names_the_run_off_the_linear_scale():
    plt = figures._pyplot()
    results = _b_results()
    for key, top in (("B1", 0.8), ("B2", 0.7), ("B3", 36.0), ("B4", 2.3)):
        results[key]["t"] = [0.0, 1.0, 2.0]
        results[key]["procrustes"] = [0.5, top, 0.1]
    fig = figures._distortion(plt, results, ["B1", "B2", "B3", "B4"])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert [label[:2] for label in labels] == ["B1", "B2", "B3", "B4"]
    assert "off the linear scale: max 36 m" in labels[2]
    assert not any("off the linear scale" in label for label in labels[:2] + labels[3:])
    assert all(ax.get_legend() is None for ax in fig.axes)
    plt.close(fig)


def test_the_split_policy_selects_its_formations_by_slice_or_index():
    from baselines.reproduction.paper_a import _selector

    assert _selector([1, 2, 3]) == slice(1, 4)
    rows = np.arange(6)
    for formations in ([0, 2], [-2, -1], [3, 1], [4]):
        np.testing.assert_array_equal(rows[_selector(formations)], rows[formations])
