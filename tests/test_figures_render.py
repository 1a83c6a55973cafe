"""The frame's scale bar and legend (formation_env/render.py): drawn, right, deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_env import presets
from formation_env.render import (
    OVERLAY_MARGIN,
    TEXT,
    Renderer,
    legend_image,
    legend_rows,
    scale_bar_length,
)
from formation_env.sim import BatchSim


@pytest.fixture
def scenario():
    return presets.get("paper_b_mu07")


def test_scale_bar_length_is_the_nearest_1_2_5_value_to_a_fifth_of_the_view():
    assert scale_bar_length(30.0) == 5.0  # 6 m wanted
    assert scale_bar_length(45.0) == 10.0  # 9 m wanted: 10 is nearer than 5
    assert scale_bar_length(100.0) == 20.0
    assert scale_bar_length(0.7) == 0.1
    for width in np.geomspace(0.01, 1e5, 400):
        length = scale_bar_length(float(width))
        mantissa = length / 10.0 ** math.floor(math.log10(length) + 1e-9)
        assert round(mantissa, 9) in (1.0, 2.0, 5.0), (width, length)
        assert 1 / 1.6 <= length / (0.2 * width) <= 1.6, (width, length)


def test_frame_draws_a_labelled_scale_bar(scenario):
    sim = BatchSim(scenario)
    renderer = Renderer(scenario)  # 600 px for 30 m: 20 px/m
    frame = renderer.frame(sim)
    assert renderer.scale_bar == (5.0, 100)
    row = renderer.height - OVERLAY_MARGIN - 7
    left = OVERLAY_MARGIN + 6
    bar = frame[row, left : left + 101]
    assert (bar == np.array(TEXT, dtype=np.uint8)).all()  # the bar, 100 px = 5 m
    plain = Renderer(scenario, scale_bar=False).frame(sim)
    assert (plain[row, left : left + 101] != np.array(TEXT, dtype=np.uint8)).any(axis=-1).all()
    corner = (slice(row - 30, row + 8), slice(0, left + 110))
    assert (frame[corner] != plain[corner]).any()  # the label and its box
    fit = Renderer(scenario, view="fit", width=600, height=400)
    fit.frame(sim)
    length, pixels = fit.scale_bar
    assert pixels == round(length * fit.camera[2])
    assert 0.1 * fit.width <= pixels <= 0.35 * fit.width


def test_frame_pastes_the_legend_bottom_right(scenario):
    sim = BatchSim(scenario)
    frame = Renderer(scenario).frame(sim)
    legend = np.asarray(legend_image(scenario.num_robots - 1, 12))
    height, width = legend.shape[:2]
    bottom, right = 600 - OVERLAY_MARGIN, 600 - OVERLAY_MARGIN
    np.testing.assert_array_equal(frame[bottom - height : bottom, right - width : right], legend)
    plain = Renderer(scenario, legend=False).frame(sim)
    assert (plain[bottom - height : bottom, right - width : right] != legend).any()
    labels = [label for _, label in legend_rows(scenario.num_robots - 1)]
    assert labels[:3] == ["leader", "followers 1-2", "desired slots"]
    assert legend_rows(1)[1] == ("followers", "follower 1")


def test_small_frames_skip_the_legend_not_the_robots(scenario):
    sim = BatchSim(scenario)
    with_legend = Renderer(scenario, width=320, height=240).frame(sim)
    without = Renderer(scenario, width=320, height=240, legend=False).frame(sim)
    np.testing.assert_array_equal(with_legend, without)  # it would cover a third of the frame
    tiny = Renderer(scenario, width=40, height=30)
    tiny.frame(sim)
    assert tiny.scale_bar is None


def test_overlays_are_deterministic(scenario):
    sim = BatchSim(scenario)
    first = Renderer(scenario).frame(sim)
    second = Renderer(scenario).frame(sim)
    np.testing.assert_array_equal(first, second)
