"""The Policy protocol shared by the scripted baselines and the learned agents (DESIGN).

Batched form (the one the reproductions and evaluations use): ``reset(view, mask)`` and
``act(view) → (B, k, 2)`` actions for the k robots the policy drives — k = 1 for a leader policy
(role "leader"), k = F for a follower policy (role "followers"), robots in index order. Actions
are wheel torques (N·m) when ``action_type == "torque"`` and unicycle commands (v m/s, ω rad/s)
when ``"unicycle"``; the simulator clips them to the robot's bounds and runs unicycle commands
through the inner wheel-speed PI loop on the dynamic plants.

A policy declares the plants it can drive (``plants``) and the model it reads from the view
(``requires``, e.g. ``{"model": "slip"}``), never from simulator internals.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from formation_env.observe import FormationView


class Policy:
    """Base class: subclasses set the class attributes and implement ``act``."""

    name: ClassVar[str] = "policy"
    description: ClassVar[str] = ""
    role: ClassVar[str] = "followers"  # "leader" or "followers"
    action_type: ClassVar[str] = "torque"  # "torque" or "unicycle"
    plants: ClassVar[tuple[str, ...]] = ("kinematic", "rigid", "slip")
    requires: ClassVar[dict[str, Any]] = {}
    paired_leader: ClassVar[str | None] = None
    """The leader law the source paper runs with this follower law (``--leader paired``)."""
    stochastic: ClassVar[bool] = False
    """True when the law draws random numbers of its own (simulated sensor noise): two
    formations in the same state then get different commands (train/es.py refuses it as a
    residual baseline, its paired episodes would not be the same)."""

    def check_plant(self, plant: str, scenario: str | None = None) -> None:
        """``ValueError`` naming the policy, the plant (and the ``scenario`` that has it, when
        given) if the policy cannot drive that plant."""
        if plant not in self.plants:
            where = f" of scenario {scenario!r}" if scenario else ""
            raise ValueError(
                f"policy {self.name!r} cannot drive the {plant!r} plant{where}; "
                f"it supports {list(self.plants)}"
            )

    def check_role(self, role: str, label: str | None = None) -> None:
        """``ValueError`` if this policy does not drive ``role`` ("leader" or "followers")."""
        if self.role != role:
            raise ValueError(
                f"policy {label or self.name!r} drives the {self.role}, not the {role}"
            )

    def reset(self, view: FormationView, mask: np.ndarray | None = None) -> None:
        """Start of an episode for every formation (or where ``mask`` (B,) is True)."""
        self.check_plant(view.plant)

    def act(self, view: FormationView) -> np.ndarray:
        raise NotImplementedError


def masked_index(batch: int, mask: np.ndarray | None) -> np.ndarray:
    """Indices of the formations a reset applies to."""
    return np.arange(batch) if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
