"""``render_mode`` handling shared by the env faces: a lazy Renderer, rgb_array frames, a window."""

from __future__ import annotations

import numpy as np

from formation_env.scenario import Scenario
from formation_env.sim import BatchSim

RENDER_MODES = ["human", "rgb_array"]


class FaceRendering:
    """What an env's ``render()``/``close()`` do for ``mode`` (None, "rgb_array" or "human")."""

    def __init__(self, scenario: Scenario, mode: str | None) -> None:
        if mode is not None and mode not in RENDER_MODES:
            raise ValueError(f"render_mode = {mode!r} is not one of {RENDER_MODES}")
        self.scenario, self.mode = scenario, mode
        self._renderer = None
        self._window = None

    def reset(self) -> None:
        """A new episode: clear the trails."""
        if self._renderer is not None:
            self._renderer.reset()

    def render(self, sim: BatchSim, formation: int = 0) -> np.ndarray | None:
        """The frame (rgb_array), None after showing it (human), or None (no render mode)."""
        if self.mode is None:
            return None
        from formation_env import render  # lazy: Pillow and matplotlib only when rendering

        if self._renderer is None:
            self._renderer = render.Renderer(self.scenario)
        frame = self._renderer.frame(sim, formation)
        if self.mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = render.HumanWindow()
        self._window.show(frame)
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None
