"""Software rendering of a formation: RGB frames (numpy + Pillow), a human window, videos.

>>> from formation_env import presets
>>> from formation_env.sim import BatchSim
>>> from formation_env.render import Renderer
>>> scenario = presets.get("paper_b_mu07")
>>> frame = Renderer(scenario, width=320, height=240).frame(BatchSim(scenario))
>>> frame.shape, frame.dtype
((240, 320, 3), dtype('uint8'))

A frame shows one formation of a :class:`~formation_env.sim.BatchSim`: the ground (μ patches
tinted by their μ, icier blue for lower μ, a 1-2-5 metre grid), the leader's path, every robot as
an oriented body with its two wheels, the look-ahead points with their fading trails, the desired
slots, a readout of the time and the shape distortion d_P (top left), a scale bar (bottom left)
and a legend of the robots and marks (bottom right). The colour legend and the measured frame
time are in docs/rendering.md. Nothing here imports matplotlib except :class:`HumanWindow`
(lazily): the frame path is Pillow's ImageDraw on a cached background.
"""

from __future__ import annotations

import math
import os
import sys
from collections import deque
from collections.abc import Iterable
from pathlib import Path as FilePath

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from formation_env import geometry
from formation_env.scenario import FrictionPatch, Scenario

VIEWS = ("follow", "fit")
VIDEO_FORMATS = (".gif", ".mp4")

GROUND = (244, 242, 236)
GRID = (224, 221, 211)
PATH = (125, 125, 125)
# μ colour ramp: deep ice blue at μ = 0, pale blue-grey at μ = 0.8, grippy tan from μ = 1.2 up.
MU_STOPS = (0.0, 0.8, 1.2)
MU_COLOURS = ((90, 150, 230), (214, 228, 240), (205, 180, 140))
WHEEL = (35, 35, 35)
TEXT = (20, 20, 20)
LEADER = (214, 39, 40)
FOLLOWERS = (
    (31, 119, 180),
    (44, 160, 44),
    (148, 103, 189),
    (255, 127, 14),
    (140, 86, 75),
    (227, 119, 194),
    (23, 190, 207),
    (188, 189, 34),
)

BODY_LENGTH = 0.5  # m, drawn along the heading around the axle centre P0
WHEEL_WIDTH = 0.08  # m
MIN_BODY_PIXELS = 14.0  # bodies smaller than this on screen are magnified (positions are not)
TRAIL_CHUNKS = 8  # fading trails are drawn as this many polylines of constant colour
SLOT_RADIUS = 0.3  # m (at least 4 px)
SCALE_FRACTION = 0.2  # the scale bar's length is the 1-2-5 value nearest this share of the width
OVERLAY_MARGIN = 8  # px between the frame's edge and the scale bar's / legend's box
BOX = (255, 255, 255)  # the readout's, scale bar's and legend's background


def mu_colour(mu: float) -> tuple[int, int, int]:
    """Ground tint for friction ``mu``: deep ice blue at μ = 0, paling to blue-grey at μ = 0.8,
    tan for grippy patches (μ ≥ 1.2); linear between the stops."""
    columns = np.array(MU_COLOURS, dtype=float).T
    return tuple(int(round(np.interp(float(mu), MU_STOPS, channel))) for channel in columns)


def robot_colour(index: int) -> tuple[int, int, int]:
    """Robot 0 (the leader) red; followers cycle through a categorical palette."""
    return LEADER if index == 0 else FOLLOWERS[(index - 1) % len(FOLLOWERS)]


def _blend(a: tuple[int, ...], b: tuple[int, ...], t: float) -> tuple[int, int, int]:
    return tuple(int(round(x + (y - x) * t)) for x, y in zip(a, b, strict=True))


def scale_bar_length(view_width: float) -> float:
    """The scale bar's length (m): the 1-2-5 × 10^k value nearest (by ratio) to
    :data:`SCALE_FRACTION` of ``view_width`` metres."""
    target = max(view_width, 1e-9) * SCALE_FRACTION
    power = 10.0 ** math.floor(math.log10(target))
    candidates = [float(f"{factor * power:.12g}") for factor in (1.0, 2.0, 5.0, 10.0)]
    return min(candidates, key=lambda length: abs(math.log(length / target)))


def _nice_spacing(span: float) -> float:
    """A 1-2-5 × 10^k grid spacing giving roughly 6 to 15 lines over ``span`` metres."""
    raw = max(span, 1e-9) / 8.0
    power = 10.0 ** math.floor(math.log10(raw))
    for factor in (1.0, 2.0, 5.0, 10.0):
        if factor * power >= raw:
            return factor * power
    return 10.0 * power


_FONTS: dict[int, ImageFont.ImageFont | ImageFont.FreeTypeFont] = {}


def _font(size: int = 14):
    if size not in _FONTS:
        try:
            _FONTS[size] = ImageFont.load_default(size=size)
        except TypeError:  # Pillow < 10.1: bitmap font only
            _FONTS[size] = ImageFont.load_default()
    return _FONTS[size]


def _swatch(draw: ImageDraw.ImageDraw, kind: str, box: tuple[int, int, int, int], count: int):
    """The legend's sample of ``kind`` drawn in ``box`` (left, top, right, bottom) px."""
    left, top, right, bottom = box
    middle = (top + bottom) / 2.0
    if kind in ("leader", "followers"):  # one body-coloured cell per robot (up to 3)
        colours = [LEADER] if kind == "leader" else FOLLOWERS[: max(1, min(count, 3))]
        step = (right - left + 2) / 3.0
        for k, colour in enumerate(colours):
            cell = (left + k * step, top, left + (k + 1) * step - 3, bottom)
            draw.rectangle(cell, fill=colour, outline=_blend(colour, (0, 0, 0), 0.5))
    elif kind == "slot":
        radius = (bottom - top) / 2.0
        centre = (left + right) / 2.0
        ring = [centre - radius, middle - radius, centre + radius, middle + radius]
        draw.ellipse(ring, outline=(40, 40, 40))
        inner = [ring[0] + 1, ring[1] + 1, ring[2] - 1, ring[3] - 1]
        draw.ellipse(inner, outline=FOLLOWERS[0], width=2)
    elif kind == "point":
        draw.line([(left, middle), (right - 6, middle)], fill=_blend(GROUND, FOLLOWERS[0], 0.6),
                  width=2)  # fmt: skip
        draw.ellipse([right - 9, middle - 3, right - 3, middle + 3], fill=FOLLOWERS[0],
                     outline=(0, 0, 0))  # fmt: skip
    else:  # the leader's path
        draw.line([(left, middle), (right, middle)], fill=PATH, width=2)


def legend_rows(num_followers: int) -> list[tuple[str, str]]:
    """(swatch kind, label) of each legend row for a formation of ``num_followers``."""
    followers = f"followers 1-{num_followers}" if num_followers > 1 else "follower 1"
    rows = [("leader", "leader")]
    if num_followers:
        rows += [("followers", followers), ("slot", "desired slots")]
    return rows + [("point", "look-ahead points, trails"), ("path", "leader's path")]


def legend_image(num_followers: int, font_size: int = 12) -> Image.Image:
    """The frame legend (an RGB image on a white box with a grey rim): one row per
    :func:`legend_rows` entry, a drawn sample then its label."""
    font = _font(font_size)
    rows = legend_rows(num_followers)
    swatch, gap, pad, line = 2 * font_size, 6, 5, font_size + 5
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    text_width = max(measure.textlength(label, font=font) for _, label in rows)
    size = (int(2 * pad + swatch + gap + math.ceil(text_width)), 2 * pad + line * len(rows))
    image = Image.new("RGB", size, BOX)
    draw = ImageDraw.Draw(image)
    draw.rectangle([0, 0, size[0] - 1, size[1] - 1], outline=(150, 150, 150))
    for k, (kind, label) in enumerate(rows):
        top = pad + k * line
        box = (pad, top + 3, pad + swatch, top + line - 3)
        _swatch(draw, kind, box, num_followers)
        draw.text((pad + swatch + gap, top + line / 2), label, fill=TEXT, font=font, anchor="lm")
    return image


def path_polyline(scenario: Scenario, spacing: float = 0.1, index: int = 0) -> np.ndarray:
    """(n, 2) points of the leader's path (m) (entry ``index`` of the path family): one lap /
    the whole curve of a finite path, and for an infinite path the stretch the reference
    travels over the episode (at least the path's default plotting stretch), sampled every
    ``spacing`` metres or so."""
    path = scenario.make_path(index)
    default = path.sample(500)
    default_length = float(np.hypot(*np.diff(default, axis=0).T).sum())
    if math.isfinite(path.length):
        length = path.length
    else:
        length = default_length
        try:
            reference = path.reference(np.linspace(0.0, scenario.episode_length, 2001))
            travelled = np.hypot(np.diff(reference.x), np.diff(reference.y)).sum()
            length = max(length, float(travelled))
        except (NotImplementedError, ValueError):
            pass
        length = max(length, abs(scenario.leader_speed) * scenario.episode_length) * 1.05
    num = int(np.clip(length / spacing, 200, 20_000)) + 1
    return path.sample(num, length=length) if not math.isfinite(path.length) else path.sample(num)


class Renderer:
    """RGB frames of one formation of a BatchSim built from ``scenario``.

    Args:
        scenario: the scenario the simulator runs (its path and μ-map are drawn).
        width, height: frame size in pixels.
        view: "follow" (a ``window``-metre square centred on the formation's centroid, redrawn
            every frame) or "fit" (the whole path and everything visited so far; the background
            is cached and rebuilt only when a robot leaves it).
        window: side of the "follow" window along the frame's shorter edge, m.
        trail_length: number of past look-ahead points kept per robot (one per ``frame`` call).
        scale_bar: draw a scale bar (bottom left; a 1-2-5 length near 1/5 of the view width).
        legend: draw the legend of the robots and marks (bottom right; only when it takes at
            most 30% of the width and of the height, i.e. from about 480 px wide).

    The trails are kept across ``frame`` calls; ``reset()`` clears them (so do a new simulator,
    another formation index, or time going backwards, i.e. a simulator reset).
    """

    def __init__(
        self,
        scenario: Scenario,
        width: int = 600,
        height: int = 600,
        view: str = "follow",
        window: float = 30.0,
        trail_length: int = 200,
        scale_bar: bool = True,
        legend: bool = True,
    ) -> None:
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, int | np.integer) or not 16 <= value <= 8192:
                raise ValueError(f"Renderer.{name} = {value!r} is outside [16, 8192] pixels")
        if view not in VIEWS:
            raise ValueError(f"Renderer.view = {view!r} is not one of {list(VIEWS)}")
        if not 0.0 < window < 1e6:
            raise ValueError(f"Renderer.window = {window!r} is outside (0, 1e6) m")
        if not isinstance(trail_length, int | np.integer) or not 0 <= trail_length <= 100_000:
            raise ValueError(f"Renderer.trail_length = {trail_length!r} is outside [0, 100000]")
        self.scenario = scenario
        self.width, self.height = int(width), int(height)
        self.view = view
        self.window = float(window)
        self.trail_length = int(trail_length)
        self.path = path_polyline(scenario)
        self._path_index = 0
        robot = scenario.robot
        self._half_axle = robot.half_axle
        self._wheel_radius = robot.wheel_radius
        self._com_offset = 0.0 if scenario.plant == "kinematic" else robot.com_offset
        self._patches = scenario.friction.patches
        self._patch_colours = [mu_colour(p.mu) for p in self._patches]
        margin = max((*scenario.desired_distance, 1.0)) + 2.0
        self._margin = margin
        starts = [scenario.leader_start[:2]]
        starts += [(s.x, s.y) for s in scenario.follower_start if s.x is not None]
        points = np.vstack([self.path, np.asarray(starts, dtype=float)])
        self._bounds = self._padded_bounds(points)
        self._background: Image.Image | None = None
        self._trail: deque[np.ndarray] = deque(maxlen=max(self.trail_length, 1))
        self._trail_key: tuple[int, int] | None = None
        self._last_time = -math.inf
        self.camera: tuple[float, float, float] | None = None
        """(centre x m, centre y m, pixels per metre) of the last frame."""
        self.show_scale_bar, self.show_legend = bool(scale_bar), bool(legend)
        self.scale_bar: tuple[float, int] | None = None
        """(length m, length px) of the last frame's scale bar; None when none was drawn."""
        self._legend = self._build_legend() if self.show_legend else None

    # --- state ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the trails."""
        self._trail.clear()
        self._last_time = -math.inf

    @property
    def trail(self) -> np.ndarray:
        """(n, R, 2) the kept look-ahead points, oldest first (m)."""
        if not self._trail:
            return np.zeros((0, self.scenario.num_robots, 2))
        return np.stack(self._trail)

    # --- the world → pixel map ------------------------------------------------------------
    def _padded_bounds(self, points: np.ndarray) -> np.ndarray:
        low = points.min(axis=0) - self._margin
        high = points.max(axis=0) + self._margin
        return np.concatenate([low, high])

    def _camera(self, points: np.ndarray) -> tuple[float, float, float]:
        """(centre x, centre y, pixels per metre) for this frame."""
        if self.view == "follow":
            centre = points.mean(axis=0)
            return float(centre[0]), float(centre[1]), min(self.width, self.height) / self.window
        low, high = self._bounds[:2], self._bounds[2:]
        if (points < low + 0.5).any() or (points > high - 0.5).any():
            self._bounds = self._padded_bounds(np.vstack([points, low, high]))
            self._background = None
            low, high = self._bounds[:2], self._bounds[2:]
        span = high - low
        scale = min(self.width / span[0], self.height / span[1])
        centre = (low + high) / 2.0
        return float(centre[0]), float(centre[1]), float(scale)

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 2) in metres → (column, row) pixel coordinates (..., 2), float, in
        the camera of the last frame (row 0 at the top: y points up on screen)."""
        if self.camera is None:
            raise RuntimeError("Renderer.to_pixels: render a frame first (the camera moves)")
        return self._to_pixels(np.asarray(points, dtype=float), self.camera)

    def _to_pixels(self, points: np.ndarray, camera: tuple[float, float, float]) -> np.ndarray:
        cx, cy, scale = camera
        pixels = np.empty(points.shape)
        pixels[..., 0] = (points[..., 0] - cx) * scale + self.width / 2.0
        pixels[..., 1] = self.height / 2.0 - (points[..., 1] - cy) * scale  # y up
        return pixels

    # --- background -----------------------------------------------------------------------
    def _draw_background(self, camera: tuple[float, float, float]) -> Image.Image:
        image = Image.new("RGB", (self.width, self.height), GROUND)
        draw = ImageDraw.Draw(image)
        cx, cy, scale = camera
        half_w, half_h = self.width / 2.0 / scale, self.height / 2.0 / scale
        spacing = _nice_spacing(2.0 * min(half_w, half_h))
        for x in np.arange(math.ceil((cx - half_w) / spacing), (cx + half_w) / spacing) * spacing:
            px = (x - cx) * scale + self.width / 2.0
            draw.line([(px, 0), (px, self.height)], fill=GRID)
        for y in np.arange(math.ceil((cy - half_h) / spacing), (cy + half_h) / spacing) * spacing:
            py = self.height / 2.0 - (y - cy) * scale
            draw.line([(0, py), (self.width, py)], fill=GRID)
        for patch, colour in zip(self._patches, self._patch_colours, strict=True):
            self._draw_patch(draw, patch, colour, camera)
        line = self._to_pixels(self.path, camera)
        draw.line(line.ravel().tolist(), fill=PATH, width=2)
        return image

    def _draw_ice(self, draw, ice, formation: int, camera) -> None:
        """This episode's ice discs of ``formation`` (drawn per reset, so not part of the cached
        background), then the leader's path again on top of them."""
        discs = ice[formation][ice[formation, :, 2] > 0]
        if not len(discs):
            return
        for x, y, radius, mu in discs:
            disc = FrictionPatch(shape="disc", center=(x, y), size=(radius,), mu=mu)
            self._draw_patch(draw, disc, mu_colour(mu), camera)
        line = self._to_pixels(self.path, camera)
        draw.line(line.ravel().tolist(), fill=PATH, width=2)

    def _draw_patch(self, draw, patch, colour, camera) -> None:
        centre = self._to_pixels(np.asarray(patch.center), camera)
        scale = camera[2]
        half = np.array(patch.size if patch.shape == "rectangle" else patch.size * 2) * scale
        low, high = centre - half, centre + half
        if (high < 0).any() or low[0] > self.width or low[1] > self.height:
            return  # off screen
        outline = _blend(colour, (0, 0, 0), 0.25)
        if patch.shape == "rectangle":
            # Clip to the canvas (a huge patch would otherwise cost Pillow time).
            box = np.clip(np.concatenate([low, high]), -2, max(self.width, self.height) + 2)
            draw.rectangle(box.tolist(), fill=colour, outline=outline)
        elif half[0] > 2 * (self.width + self.height):
            angle = np.linspace(0.0, 2 * np.pi, 721)
            ring = centre + half[0] * np.stack([np.cos(angle), np.sin(angle)], -1)
            draw.polygon(ring.ravel().tolist(), fill=colour, outline=outline)
        else:
            draw.ellipse([*low, *high], fill=colour, outline=outline)
        if half.min() >= 14:
            draw.text(tuple(centre), f"mu={patch.mu:g}", fill=outline, font=_font(), anchor="mm")

    def _base_image(self, camera: tuple[float, float, float]) -> Image.Image:
        if self.view == "follow":
            return self._draw_background(camera)
        if self._background is None:
            self._background = self._draw_background(camera)
        return self._background.copy()

    # --- the frame ------------------------------------------------------------------------
    def _remember(self, sim, formation: int, look_ahead: np.ndarray) -> None:
        key = (id(sim), formation)
        time = float(sim.time[formation])
        if key != self._trail_key or time < self._last_time:
            self.reset()
            self._trail_key = key
        if time != self._last_time and self.trail_length > 0:
            self._trail.append(look_ahead.copy())
        self._last_time = time

    def frame(self, sim, formation: int = 0) -> np.ndarray:
        """(height, width, 3) uint8 RGB frame of formation ``formation`` of ``sim``."""
        if not 0 <= formation < sim.batch_size:
            raise ValueError(
                f"Renderer.frame: formation = {formation!r} is outside [0, {sim.batch_size})"
            )
        index = int(sim.path_index[formation])
        if index != self._path_index:  # this formation follows another path of the family
            self.path, self._path_index = path_polyline(self.scenario, index=index), index
            start = self.scenario.leader_start[:2]
            self._bounds = self._padded_bounds(np.vstack([self.path, start]))
            self._background = None
        state = sim.state[formation]
        look_ahead = sim.look_ahead_points()[formation]
        desired = sim.desired_points()[formation]
        distortion = float(geometry.procrustes_distance(look_ahead, desired))
        self._remember(sim, formation, look_ahead)
        heading = state[:, 2]
        unit = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        normal = np.stack([-unit[:, 1], unit[:, 0]], axis=-1)
        axle = state[:, :2] - self._com_offset * unit  # P0 = Pc − d·u (P0 itself if kinematic)

        camera = self.camera = self._camera(np.vstack([look_ahead, axle]))
        image = self._base_image(camera)
        draw = ImageDraw.Draw(image)
        scale = camera[2]
        self._draw_ice(draw, sim.ice_patches, formation, camera)
        self._draw_trails(draw, camera)
        slot_radius = max(SLOT_RADIUS * scale, 4.0)
        for j, point in enumerate(self._to_pixels(desired, camera)[1:], start=1):
            box = [*(point - slot_radius - 1), *(point + slot_radius + 1)]
            draw.ellipse(box, outline=(40, 40, 40))  # a dark rim keeps it visible on ice
            draw.ellipse(
                [box[0] + 1, box[1] + 1, box[2] - 1, box[3] - 1], outline=robot_colour(j), width=2
            )

        magnify = max(1.0, MIN_BODY_PIXELS / (BODY_LENGTH * scale))
        half_length, half_width = BODY_LENGTH / 2 * magnify, self._half_axle * magnify
        u, n = unit[:, None, :], normal[:, None, :]
        signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float)
        body = axle[:, None, :] + signs[:, :1] * half_length * u + signs[:, 1:] * half_width * n
        wheel_half = np.array([self._wheel_radius, WHEEL_WIDTH / 2]) * magnify
        nose = axle + half_length * 1.6 * unit
        sides = np.array([1.0, -1.0])[None, :, None, None]  # left wheel (+b·n), right wheel
        wheel_centres = axle[:, None, None, :] + sides * half_width * n[:, None]
        wheels = (
            wheel_centres
            + signs[:, :1] * wheel_half[0] * u[:, None]
            + signs[:, 1:] * wheel_half[1] * n[:, None]
        )  # (R, 2 wheels, 4 corners, 2)
        wheels_px = self._to_pixels(wheels, camera)
        body_px = self._to_pixels(body, camera)
        nose_px, axle_px = self._to_pixels(nose, camera), self._to_pixels(axle, camera)
        points_px = self._to_pixels(look_ahead, camera)
        for j in range(state.shape[0]):
            colour = robot_colour(j)
            draw.polygon(
                body_px[j].ravel().tolist(), fill=colour, outline=_blend(colour, (0, 0, 0), 0.5)
            )
            for wheel in wheels_px[j]:
                draw.polygon(wheel.ravel().tolist(), fill=WHEEL)
            draw.line([*axle_px[j], *nose_px[j]], fill=(255, 255, 255), width=2)
            x, y = points_px[j]
            draw.ellipse([x - 3, y - 3, x + 3, y + 3], fill=colour, outline=(0, 0, 0))

        text = f"t = {float(sim.time[formation]):.2f} s  d_P = {distortion:.3f} m"
        box = draw.textbbox((8, 6), text, font=_font())
        draw.rectangle([box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3], fill=BOX)
        draw.text((8, 6), text, fill=TEXT, font=_font())
        self.scale_bar = self._draw_scale_bar(draw, scale) if self.show_scale_bar else None
        if self._legend is not None:
            corner = (self.width - OVERLAY_MARGIN, self.height - OVERLAY_MARGIN)
            image.paste(
                self._legend, (corner[0] - self._legend.width, corner[1] - self._legend.height)
            )
        return np.asarray(image, dtype=np.uint8).copy()

    # --- overlays -------------------------------------------------------------------------
    def _overlay_font_size(self) -> int:
        return 12 if min(self.width, self.height) >= 400 else 10

    def _build_legend(self) -> Image.Image | None:
        """The cached legend, or None when it would take too much of the frame."""
        image = legend_image(self.scenario.num_robots - 1, self._overlay_font_size())
        fits = image.width <= 0.3 * self.width and image.height <= 0.3 * self.height
        return image if fits else None

    def _draw_scale_bar(self, draw, scale: float) -> tuple[float, int] | None:
        """A bar of :func:`scale_bar_length` metres, labelled, in a white box at the bottom
        left; returns (length m, length px), None on a frame too small for it."""
        size = self._overlay_font_size()
        if min(self.width, self.height) < 4 * size + 2 * OVERLAY_MARGIN:
            return None
        length = scale_bar_length(self.width / scale)
        pixels = int(round(length * scale))
        left = OVERLAY_MARGIN + 6
        bar = self.height - OVERLAY_MARGIN - 7  # the bar's row
        label = f"{length:g} m"
        font = _font(size)
        text = draw.textbbox((left, bar - 7), label, font=font, anchor="ls")
        right = max(left + pixels, text[2])
        draw.rectangle([left - 6, text[1] - 4, right + 6, bar + 6], fill=BOX)
        draw.line([(left, bar), (left + pixels, bar)], fill=TEXT, width=3)
        for x in (left, left + pixels):
            draw.line([(x, bar - 5), (x, bar + 4)], fill=TEXT, width=2)
        draw.text((left, bar - 7), label, fill=TEXT, font=font, anchor="ls")
        return length, pixels

    def _draw_trails(self, draw, camera) -> None:
        count = len(self._trail)
        if count < 2:
            return
        pixels = self._to_pixels(np.stack(self._trail), camera)  # (n, R, 2)
        edges = np.linspace(0, count - 1, min(TRAIL_CHUNKS, count - 1) + 1).round().astype(int)
        chunks = len(edges) - 1
        for j in range(pixels.shape[1]):
            colour = robot_colour(j)
            for k in range(chunks):
                segment = pixels[edges[k] : edges[k + 1] + 1, j]
                if len(segment) < 2:
                    continue
                shade = _blend(GROUND, colour, 0.15 + 0.85 * (k + 1) / chunks)
                draw.line(segment.ravel().tolist(), fill=shade, width=2)


# --- human mode -------------------------------------------------------------------------------
# matplotlib's file-only backends (its rcsetup.non_interactive_bk, gone in 3.11).
NON_INTERACTIVE_BACKENDS = frozenset({"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"})


def _require_display() -> None:
    """Raise RuntimeError unless a matplotlib window can be shown."""
    headless = sys.platform not in ("darwin", "win32") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )
    backend = ""
    if not headless:
        import matplotlib

        backend = str(matplotlib.get_backend()).lower()
        headless = backend in NON_INTERACTIVE_BACKENDS
    if headless:
        raise RuntimeError(
            "render mode 'human' needs a display, and none is available "
            f"(DISPLAY/WAYLAND_DISPLAY unset or matplotlib backend {backend or 'agg'!r} is "
            "non-interactive); use 'rgb_array' frames or `formation render ... --out file.mp4`"
        )


class HumanWindow:
    """Shows frames in a matplotlib window. Raises ``RuntimeError`` at construction when no
    display is available. ``fps`` (frames per second) paces ``show``; None shows as fast as
    the frames come."""

    def __init__(self, title: str = "formation-env", fps: float | None = None) -> None:
        _require_display()
        if fps is not None and not 0.0 < fps <= 1000.0:
            raise ValueError(f"HumanWindow.fps = {fps!r} is outside (0, 1000] or None")
        self.title = title
        self._pause = 1.0 / fps if fps else 1e-3
        self._figure = None
        self._image = None

    def show(self, frame: np.ndarray) -> None:
        """Display ``frame`` (H, W, 3) uint8, opening the window on first use."""
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            height, width = frame.shape[:2]
            self._figure = plt.figure(self.title, figsize=(width / 100, height / 100), dpi=100)
            axes = self._figure.add_axes((0.0, 0.0, 1.0, 1.0))
            axes.set_axis_off()
            self._image = axes.imshow(frame, interpolation="nearest")
            plt.show(block=False)
        else:
            self._image.set_data(frame)
        self._figure.canvas.draw_idle()
        plt.pause(self._pause)

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None


# --- videos -----------------------------------------------------------------------------------
def check_video_path(path: str | FilePath) -> str:
    """The lower-case suffix of a video path; ValueError listing the valid ones otherwise."""
    suffix = FilePath(path).suffix.lower()
    if suffix not in VIDEO_FORMATS:
        raise ValueError(
            f"write_video: unknown video suffix {suffix!r} in {str(path)!r}; "
            f"valid: {list(VIDEO_FORMATS)}"
        )
    return suffix


class VideoWriter:
    """Streams frames to a .gif (Pillow, through imageio) or .mp4 (H.264, imageio-ffmpeg).

    >>> with VideoWriter("run.gif", fps=25) as video:  # doctest: +SKIP
    ...     video.append(frame)
    """

    def __init__(self, path: str | FilePath, fps: float = 25.0) -> None:
        self.suffix = check_video_path(path)
        if not 0.0 < fps <= 1000.0:
            raise ValueError(f"write_video: fps = {fps!r} is outside (0, 1000]")
        try:
            import imageio.v2 as imageio_v2
            import imageio.v3 as imageio_v3
        except ImportError as error:
            raise ImportError("writing videos needs imageio: pip install imageio") from error
        self.path = FilePath(path)
        self.fps = float(fps)
        self.count = 0
        self._shape: tuple[int, ...] | None = None
        if self.suffix == ".gif":
            self._writer = imageio_v3.imopen(self.path, "w", plugin="pillow")
            # GIF delays are in hundredths of a second; Pillow takes milliseconds.
            self._options = {"duration": 1000.0 / self.fps, "loop": 0}
        else:
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError as error:
                raise ImportError(
                    "writing .mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg"
                ) from error
            self._writer = imageio_v2.get_writer(
                self.path,
                format="FFMPEG",
                mode="I",
                fps=self.fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=1,  # we pad to even sizes ourselves instead of resizing
            )
            self._options = {}

    def append(self, frame: np.ndarray) -> None:
        """Add one (H, W, 3) uint8 frame; every frame must have the first one's shape."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(
                f"write_video: frames must be (H, W, 3) uint8, got {frame.shape} {frame.dtype}"
            )
        if self._shape is None:
            self._shape = frame.shape
        elif frame.shape != self._shape:
            raise ValueError(f"write_video: frame shape {frame.shape} != first {self._shape}")
        if self.suffix == ".gif":
            self._writer.write(frame, is_batch=False, **self._options)
        else:
            height, width = frame.shape[:2]  # yuv420p needs even sizes
            frame = np.pad(frame, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")
            self._writer.append_data(frame)
        self.count += 1

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_video(frames: Iterable[np.ndarray], path: str | FilePath, fps: float = 25.0) -> int:
    """Write ``frames`` ((H, W, 3) uint8 each) to ``path`` (.gif or .mp4) at ``fps`` frames
    per second; returns the number of frames. An unknown suffix raises ``ValueError`` listing
    the valid ones, before any frame is consumed."""
    check_video_path(path)
    with VideoWriter(path, fps) as video:
        for frame in frames:
            video.append(frame)
    if video.count == 0:
        FilePath(path).unlink(missing_ok=True)
        raise ValueError(f"write_video: no frames to write to {str(path)!r}")
    return video.count
