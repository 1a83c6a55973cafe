"""A trained SB3 model behind the baselines' Policy protocol (DESIGN: agents and baselines alike).

:class:`LearnedPolicy` builds each follower's observation from the :class:`FormationView` exactly
as the environment faces do (:func:`formation_env.observe.follower_observations`, then the same
finite clip), applies the saved ``VecNormalize`` observation statistics, runs the model
(deterministic by default) and scales the normalised action to wheel torques or (v, ω) commands —
plus the residual baseline's action for a residual policy. Observation noise, observation delay
and actuation delay are properties of the environment, not of the policy: they are not applied.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import baselines
from baselines.base import Policy
from formation_env import estimation, hooks, observation_spec
from formation_env.episode import action_scale, finite_observations
from formation_env.hooks import ObservationTerm
from formation_env.observe import FormationView, follower_observations
from formation_env.scenario import PLANTS


@dataclass(frozen=True)
class Normalization:
    """The observation statistics of SB3's ``VecNormalize`` (running mean and variance)."""

    mean: np.ndarray
    var: np.ndarray
    clip: float = 10.0
    epsilon: float = 1e-8

    def apply(self, observations: np.ndarray) -> np.ndarray:
        scaled = (observations - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(scaled, -self.clip, self.clip).astype(np.float32)

    def save(self, filename: Any) -> None:
        np.savez(filename, mean=self.mean, var=self.var, clip=self.clip, epsilon=self.epsilon)

    @classmethod
    def load(cls, filename: Any) -> Normalization:
        with np.load(filename) as data:
            return cls(data["mean"], data["var"], float(data["clip"]), float(data["epsilon"]))


def renamed_options(metadata: dict[str, Any]) -> dict[str, Any]:
    """A copy of a saved model's metadata with the old name of ``true_mu`` (``mu_estimate``,
    which always appended the true μ) renamed, in the options and in the observation field
    names, with a FutureWarning when the model used it."""
    metadata = dict(metadata)
    if "mu_estimate" in metadata:
        used = bool(metadata.pop("mu_estimate"))
        metadata.setdefault("true_mu", used)
        if used:
            warnings.warn(
                "this model was saved with mu_estimate, now named true_mu (the true μ under "
                "the robot); it loads as a true_mu model",
                FutureWarning,
                stacklevel=3,
            )
    fields = metadata.get("observation_fields")
    if fields is not None:
        metadata["observation_fields"] = ["true_mu" if f == "mu_estimate" else f for f in fields]
    return metadata


class LearnedPolicy(Policy):
    """Followers driven by an SB3 model (parameter sharing: one model for every follower)."""

    name = "learned"
    description = "a trained Stable-Baselines3 follower policy"
    role = "followers"

    def __init__(
        self,
        model: Any,
        metadata: dict[str, Any],
        normalization: Normalization | None = None,
        deterministic: bool = True,
        extra_observations: Sequence[ObservationTerm] = (),
    ) -> None:
        """``metadata``: the environment options the model was trained with (``action_type``,
        ``slip_signals``, ``true_mu``, ``residual``), as written by ``train``.
        ``extra_observations``: the numpy ``ObservationTerm`` hooks the model was trained with
        (functions are not saved with a model; a compiled term needs the simulator and is
        refused here)."""
        metadata = renamed_options(metadata)
        compiled = [t.name for t in extra_observations if t.compiled]
        if compiled:
            raise ValueError(
                f"LearnedPolicy: compiled observation terms {compiled} read the simulator, not "
                "the view; pass a numpy twin of each"
            )
        self.extra_observations = tuple(extra_observations)
        self.fields = observation_spec.names(
            bool(metadata.get("slip_signals")), bool(metadata.get("true_mu")),
            bool(metadata.get("residual")),
            extra=[f for term in self.extra_observations for f in term.fields()],
            estimated_mu=bool(metadata.get("estimated_mu")),
        )  # fmt: skip
        self._check_layout(model, metadata)
        self.estimator = None  # the followers' own μ estimators (an estimated_mu model)
        if metadata.get("estimated_mu"):
            self.estimator = estimation.SlipEstimator()
            self.plants = ("slip",)
            self.stochastic = True  # the estimator draws its sensors' noise
        self.model = model
        self.metadata = dict(metadata)
        self.normalization = normalization
        self.deterministic = deterministic
        self.action_type = metadata["action_type"]
        if self.estimator is None:
            self.plants = ("rigid", "slip") if self.action_type == "torque" else PLANTS
        self.requires = {"mu": True} if metadata.get("true_mu") else {}
        self.residual = None
        if metadata.get("residual"):
            self.residual = baselines.make(metadata["residual"])
            self.name = f"residual_{metadata['residual']}"

    def _check_layout(self, model: Any, metadata: dict[str, Any]) -> None:
        """The observation this policy builds must be the one the model was trained on (the
        names recorded by ``train``, and the model's own input size)."""
        trained = metadata.get("observation_fields")
        if trained is not None and list(trained) != list(self.fields):
            missing = [n for n in trained if n not in self.fields]
            extra = [n for n in self.fields if n not in trained]
            raise ValueError(
                f"LearnedPolicy: the model was trained on observation fields {list(trained)}; "
                f"this policy would build {list(self.fields)} (missing {missing}, unexpected "
                f"{extra}): pass the same extra_observations and env options"
            )
        space = getattr(model, "observation_space", None)
        shape = getattr(space, "shape", None)
        if shape is not None and tuple(shape) != (len(self.fields),):
            raise ValueError(
                f"LearnedPolicy: the model takes observations of shape {tuple(shape)}; this "
                f"policy builds {len(self.fields)} entries ({list(self.fields)})"
            )

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        super().reset(view, mask)
        if self.residual is not None:
            self.residual.reset(view, mask)
        if self.estimator is not None:
            self.estimator.reset(view, mask)

    def _scale(self, view: FormationView) -> np.ndarray:
        return action_scale(view.robot, self.action_type)

    def normalized_actions(
        self, view: FormationView, base_action: np.ndarray | None = None
    ) -> np.ndarray:
        """(B, F, 2) the model's actions in [−1, 1]; ``base_action`` (B, F, 2) is the residual
        baseline's action on this view (observed by residual policies)."""
        residual_action = None
        if self.residual is not None:
            if base_action is None:
                base_action = self.residual.act(view)
            residual_action = base_action / self._scale(view)
        slip, mu = bool(self.metadata.get("slip_signals")), bool(self.metadata.get("true_mu"))
        observations = follower_observations(view, slip, mu, residual_action)
        if self.estimator is not None:  # stateful: once per call, as the env once per step
            estimates = self.estimator.update(view)[:, 1:, estimation.MU, None]
            observations = np.concatenate([observations, estimates], axis=-1)
        if self.extra_observations:
            shape = view.distance.shape
            blocks = hooks.evaluate(self.extra_observations, view, shape)
            observations = np.concatenate([observations, *blocks], axis=-1)
        observations = finite_observations(observations)
        flat = observations.reshape(-1, observations.shape[-1])
        if self.normalization is not None:
            flat = self.normalization.apply(flat)
        actions, _ = self.model.predict(flat, deterministic=self.deterministic)
        return np.clip(np.asarray(actions, dtype=float), -1.0, 1.0).reshape(
            view.batch_size, view.num_followers, 2
        )

    def act(self, view: FormationView) -> np.ndarray:
        """(B, F, 2) wheel torques (N·m) or (v, ω) commands, as the environment applies them."""
        if self.residual is None:
            return self.normalized_actions(view) * self._scale(view)
        base = self.residual.act(view)
        scale = float(self.metadata.get("residual_scale", 1.0)) * self._scale(view)
        return self.normalized_actions(view, base) * scale + base
