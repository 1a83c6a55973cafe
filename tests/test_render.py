"""The software renderer, videos, the human window's guard and `formation render`."""

from __future__ import annotations

import argparse
import subprocess
import sys

import numpy as np
import pytest

from formation_env import presets
from formation_env.render import (
    GROUND,
    Renderer,
    mu_colour,
    path_polyline,
    robot_colour,
    write_video,
)
from formation_env.scenario import Friction, FrictionPatch
from formation_env.sim import BatchSim

imageio = pytest.importorskip("imageio.v3")


@pytest.fixture
def scenario():
    return presets.get("paper_b_mu07")


def _pixel(frame: np.ndarray, renderer: Renderer, point) -> tuple[int, ...]:
    column, row = np.round(renderer.to_pixels(np.asarray(point, dtype=float))).astype(int)
    return tuple(int(c) for c in frame[row, column])


def _body_point(sim: BatchSim, j: int, behind: float = 0.15) -> np.ndarray:
    """A point inside robot j's body: on its axis, ``behind`` metres behind the axle centre."""
    state = sim.state[0, j]
    unit = np.array([np.cos(state[2]), np.sin(state[2])])
    axle = state[:2] - sim.scenario.robot.com_offset * unit
    return axle - behind * unit


def test_frame_shape_dtype_and_content(scenario):
    sim = BatchSim(scenario)
    frame = Renderer(scenario, width=160, height=120).frame(sim)
    assert frame.shape == (120, 160, 3)
    assert frame.dtype == np.uint8
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) > 10  # ground, grid, path, three robots, wheels, slots, text
    assert (frame != np.array(GROUND, dtype=np.uint8)).any(axis=-1).mean() > 0.01


def test_robots_drawn_where_they_are(scenario):
    sim = BatchSim(scenario)
    renderer = Renderer(scenario)
    frame = renderer.frame(sim)
    for j in range(scenario.num_robots):
        assert _pixel(frame, renderer, _body_point(sim, j)) == robot_colour(j), f"robot {j}"
    assert robot_colour(0) not in {robot_colour(j) for j in range(1, scenario.num_robots)}
    # World axes: follower 1 starts at (-4, 4), up and to the left of the leader at (0, 0).
    leader, follower = renderer.to_pixels(sim.state[0, :2, :2])
    assert follower[0] < leader[0] and follower[1] < leader[1]
    # Moving the leader moves its drawing: the old spot is no longer red.
    old_spot = _body_point(sim, 0)
    sim.state[0, 0, 1] += 3.0
    moved = renderer.frame(sim)
    assert _pixel(moved, renderer, old_spot) != robot_colour(0)
    assert _pixel(moved, renderer, _body_point(sim, 0)) == robot_colour(0)


def test_desired_slots_and_look_ahead_points_drawn(scenario):
    sim = BatchSim(scenario)
    renderer = Renderer(scenario)
    frame = renderer.frame(sim)
    slot = sim.desired_points()[0, 1]
    column, row = np.round(renderer.to_pixels(slot)).astype(int)
    ring = frame[row - 8 : row + 9, column - 8 : column + 9].reshape(-1, 3)
    assert (ring == np.array(robot_colour(1), dtype=np.uint8)).all(axis=-1).any()
    point = sim.look_ahead_points()[0, 2]
    assert _pixel(frame, renderer, point) == robot_colour(2)


def test_trails_grow_are_drawn_and_reset_clears(scenario):
    sim = BatchSim(scenario)
    renderer = Renderer(scenario, trail_length=5)
    actions = np.zeros((1, scenario.num_robots, 2))
    for count in range(1, 8):
        for _ in range(200):  # 0.5 m per frame: the trail reaches out from under the bodies
            sim.step(actions)
        renderer.frame(sim)
        assert len(renderer.trail) == min(count, 5)
    assert renderer.trail.shape == (5, scenario.num_robots, 2)
    np.testing.assert_allclose(renderer.trail[-1], sim.look_ahead_points()[0])
    with_trail = renderer.frame(sim)  # same time: no new trail point
    assert len(renderer.trail) == 5
    fresh = Renderer(scenario, trail_length=5)
    without_trail = fresh.frame(sim)
    assert (with_trail != without_trail).any()
    renderer.reset()
    assert len(renderer.trail) == 0
    renderer.frame(sim)
    assert len(renderer.trail) == 1
    sim.reset()  # time goes back: the trail starts over
    renderer.frame(sim)
    assert len(renderer.trail) == 1


def test_mu_patches_tint_the_ground(scenario):
    patches = (
        FrictionPatch(shape="disc", center=(0.0, -9.0), size=(3.0,), mu=0.1),
        FrictionPatch(shape="rectangle", center=(2.0, 9.0), size=(3.0, 2.0), mu=0.5),
    )
    patched = scenario.replace(friction=Friction(mu=0.7, patches=patches))
    frames = {}
    for name, s in (("plain", scenario), ("patched", patched)):
        renderer = Renderer(s)
        frames[name] = (renderer.frame(BatchSim(s)), renderer)
    for patch in patches:
        spot = (patch.center[0] + 1.3, patch.center[1] + 1.3)  # inside, off the label
        plain = _pixel(frames["plain"][0], frames["plain"][1], spot)
        tinted = _pixel(frames["patched"][0], frames["patched"][1], spot)
        assert plain != tinted
        assert tinted == mu_colour(patch.mu)
    icy, dry = mu_colour(0.1), mu_colour(0.7)
    assert icy[2] - icy[0] > dry[2] - dry[0]  # lower μ is bluer


def test_fit_view_shows_the_whole_path(scenario):
    sim = BatchSim(scenario)
    renderer = Renderer(scenario, width=300, height=200, view="fit")
    frame = renderer.frame(sim)
    corners = renderer.to_pixels(path_polyline(scenario)[[0, -1]])
    assert ((corners >= 0) & (corners < [300, 200])).all()
    # The path covers the leader's 62.5 m of travel over the episode.
    polyline = path_polyline(scenario)
    assert np.hypot(*np.diff(polyline, axis=0).T).sum() >= 62.0
    assert frame.shape == (200, 300, 3)


def test_bad_arguments(scenario):
    with pytest.raises(ValueError, match="view"):
        Renderer(scenario, view="orbit")
    with pytest.raises(ValueError, match="width"):
        Renderer(scenario, width=0)
    with pytest.raises(ValueError, match="formation"):
        Renderer(scenario).frame(BatchSim(scenario, batch_size=2), formation=2)


def test_frame_path_does_not_import_matplotlib():
    code = (
        "import sys\n"
        "from formation_env import presets\n"
        "from formation_env.render import Renderer\n"
        "from formation_env.sim import BatchSim\n"
        "s = presets.get('paper_b_mu07')\n"
        "Renderer(s).frame(BatchSim(s))\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def _frames(count=6, height=40, width=50):
    return [np.full((height, width, 3), 30 * k, dtype=np.uint8) for k in range(count)]


def test_write_video_gif(tmp_path):
    path = tmp_path / "clip.gif"
    assert write_video(iter(_frames()), path, fps=10) == 6
    video = imageio.imread(path)
    assert video.shape[:3] == (6, 40, 50)
    np.testing.assert_array_equal(video[:, 10, 10, 0], [30 * k for k in range(6)])
    assert imageio.immeta(path)["duration"] == 100  # ms per frame at 10 fps


def test_write_video_mp4(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    path = tmp_path / "clip.mp4"
    assert write_video(_frames(height=41, width=51), path, fps=25) == 6  # odd sizes padded
    import imageio.v2 as imageio_v2

    with imageio_v2.get_reader(path) as reader:
        video = np.stack(list(reader.iter_data()))
        assert reader.get_meta_data()["fps"] == 25
    assert video.shape == (6, 42, 52, 3)
    assert abs(int(video[-1, 10, 10, 0]) - 150) < 8  # lossy, but the content survives


def test_write_video_rejects_unknown_suffix_and_no_frames(tmp_path):
    with pytest.raises(ValueError, match=r"\.gif.*\.mp4"):
        write_video(_frames(), tmp_path / "clip.avi", fps=25)
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "empty.gif", fps=25)
    assert not (tmp_path / "empty.gif").exists()


def test_render_command_writes_a_short_gif(tmp_path):
    from train import render_command

    parser = argparse.ArgumentParser(prog="formation")
    render_command.add_parser(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "b2.gif"
    args = parser.parse_args(
        ["render", "paper_b_mu07", "--policy", "lpsi_io", "--out", str(out), "--seconds", "1",
         "--fps", "10", "--width", "120", "--height", "96"]
    )  # fmt: skip
    assert args.func(args) == 0
    video = imageio.imread(out)
    assert video.shape[:3] == (10, 96, 120)  # one frame every 100 control steps of 1 ms
    assert not (video[0] == video[-1]).all()  # the formation moved


def test_human_mode_without_display_raises(monkeypatch):
    from formation_env.render import HumanWindow

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(RuntimeError, match="display"):
        HumanWindow()
    import matplotlib

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    with pytest.raises(RuntimeError, match="display"):
        HumanWindow()
