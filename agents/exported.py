"""A follower exported from another training engine (Ray RLlib) as a plain MLP, read and run
with numpy alone: no torch, no ray at evaluation time.

``NAME.npz`` holds the actor's layers ``weight_0, bias_0, …`` (PyTorch ``nn.Linear`` layout:
weight (out, in)), tanh between them, and ``log_std`` (the Gaussian's state-independent log
standard deviation); ``NAME.policy.json`` (the same sidecar as an SB3 model's, with ``algo``
``"rllib_ppo"``) records the env options it was trained with. :func:`agents.load` returns it
behind the same :class:`agents.policy.LearnedPolicy` as an SB3 model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from agents.model_files import ModelFileError

EXPORTED_ALGORITHMS = ("rllib_ppo", "es")
"""The ``algo`` values of an exported MLP's sidecar: Ray RLlib's PPO (train/rllib), evolution
strategies (train/es.py)."""


class MLPModel:
    """The SB3-like surface :class:`LearnedPolicy` uses: ``observation_space`` and
    ``predict(observations (N, n), deterministic) → (actions (N, 2), None)``.

    With an ``anchor`` (``anchor_index`` (k,) entries and their ``anchor_value`` (k,)), the
    output is net(x) − net(x with those entries set to their anchor values): it is exactly 0
    wherever the anchored entries take those values, whatever the others read (the ES
    residual's "no correction on the desired formation", train/es.py)."""

    def __init__(
        self,
        weights: list[np.ndarray],
        biases: list[np.ndarray],
        log_std: np.ndarray,
        seed: int | None = None,
        anchor_index: np.ndarray | None = None,
        anchor_value: np.ndarray | None = None,
    ) -> None:
        self.weights = [np.asarray(w, dtype=np.float64) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float64) for b in biases]
        self.log_std = np.asarray(log_std, dtype=np.float64)
        if (anchor_index is None) != (anchor_value is None):
            raise ValueError("MLPModel: anchor_index and anchor_value come together")
        self.anchor_index = None if anchor_index is None else np.asarray(anchor_index, np.int64)
        self.anchor_value = None if anchor_value is None else np.asarray(anchor_value, float)
        inputs = self.weights[0].shape[1]
        self.observation_space = spaces.Box(-np.inf, np.inf, (inputs,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (self.weights[-1].shape[0],), np.float32)
        self._rng = np.random.default_rng(seed)

    def mean(self, observations: np.ndarray) -> np.ndarray:
        x = np.asarray(observations, dtype=np.float64)
        if self.anchor_index is None:
            return self._net(x)
        anchored = x.copy()
        anchored[..., self.anchor_index] = self.anchor_value
        return self._net(x) - self._net(anchored)

    def _net(self, x: np.ndarray) -> np.ndarray:
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = x @ w.T + b
            if i < last:
                x = np.tanh(x)
        return x

    def predict(self, observations: np.ndarray, deterministic: bool = True) -> tuple[Any, None]:
        mean = self.mean(observations)
        if deterministic:
            return mean, None
        return mean + np.exp(self.log_std) * self._rng.standard_normal(mean.shape), None

    def save(self, path: Path) -> None:
        arrays = {f"weight_{i}": w for i, w in enumerate(self.weights)}
        arrays |= {f"bias_{i}": b for i, b in enumerate(self.biases)}
        if self.anchor_index is not None:
            arrays |= {"anchor_index": self.anchor_index, "anchor_value": self.anchor_value}
        np.savez(path, log_std=self.log_std, **arrays)

    @classmethod
    def load(cls, path: Path) -> MLPModel:
        """Read and check ``path``: consecutive layers whose sizes chain, finite values."""
        try:
            with np.load(path) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError) as error:
            raise ModelFileError(path, f"is not a readable .npz ({error})") from None
        count = sum(key.startswith("weight_") for key in arrays)
        try:
            weights = [arrays[f"weight_{i}"] for i in range(count)]
            biases = [arrays[f"bias_{i}"] for i in range(count)]
            log_std = arrays["log_std"]
        except KeyError as error:
            raise ModelFileError(path, f"lacks the array {error} of an exported MLP") from None
        if count == 0:
            raise ModelFileError(path, "holds no layers (weight_0, bias_0, …)")
        for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
            previous = weights[i - 1].shape[0] if i else w.shape[1] if w.ndim == 2 else -1
            if w.ndim != 2 or b.shape != (w.shape[0],) or w.shape[1] != previous:
                raise ModelFileError(
                    path, f"layer {i}: weight {w.shape} and bias {b.shape} do not chain"
                )
        if log_std.shape != (weights[-1].shape[0],):
            raise ModelFileError(path, f"log_std {log_std.shape} != ({weights[-1].shape[0]},)")
        if not all(np.isfinite(a).all() for a in [*weights, *biases, log_std]):
            raise ModelFileError(path, "holds non-finite weights")
        index, value = arrays.get("anchor_index"), arrays.get("anchor_value")
        if (index is None) != (value is None):
            raise ModelFileError(path, "holds only one of anchor_index and anchor_value")
        if index is not None:
            inputs = weights[0].shape[1]
            if (
                index.ndim != 1 or value.shape != index.shape
                or not np.issubdtype(index.dtype, np.integer)
                or not ((0 <= index) & (index < inputs)).all() or not np.isfinite(value).all()
            ):  # fmt: skip
                raise ModelFileError(
                    path, f"anchor_index {index.tolist()} / anchor_value {value.tolist()} are "
                    f"not entries of the {inputs} inputs with finite values",
                )  # fmt: skip
        return cls(weights, biases, log_std, anchor_index=index, anchor_value=value)
