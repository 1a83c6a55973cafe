"""Scripted baseline controllers (docs/controllers.md), each a Policy, by name.

>>> import baselines
>>> sorted(baselines.available())[:3]
['itvsmc', 'kanayama', 'leader_io']
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from baselines.base import Policy

# name → (module, class). Imported lazily so that asking for one loads only that one.
_REGISTRY: dict[str, tuple[str, str]] = {
    "leader_io": ("baselines.leader", "LeaderIO"),
    "leader_slip": ("baselines.leader", "LeaderSlip"),
    "leader_speed_governor": ("baselines.speed_governor", "LeaderSpeedGovernor"),
    "kanayama": ("baselines.kanayama", "Kanayama"),
    "lpsi_kinematic": ("baselines.lpsi", "LPsiKinematic"),
    "lpsi_io": ("baselines.lpsi", "LPsiIO"),
    "lpsi_slip": ("baselines.lpsi", "LPsiSlip"),
    "lpsi_slip_estimated": ("baselines.lpsi", "LPsiSlipEstimated"),
    "lpsi_slip_robust": ("baselines.lpsi", "LPsiSlipRobust"),
    "itvsmc": ("baselines.sliding_mode", "ITVSMC"),
    "smc": ("baselines.sliding_mode", "SMC"),
}


def _class(name: str) -> type[Policy]:
    if name not in _REGISTRY:
        raise ValueError(f"unknown baseline {name!r}; available: {sorted(_REGISTRY)}")
    module, cls = _REGISTRY[name]
    return getattr(import_module(module), cls)


def make(name: str, **params: Any) -> Policy:
    """The baseline called ``name``, with its documented parameters overridden by ``params``."""
    return _class(name)(**params)


def available() -> dict[str, str]:
    """Name → one line: what it is, its role, its action type and the model it assumes."""
    out = {}
    for name in _REGISTRY:
        cls = _class(name)
        model = cls.requires.get("model", "none")
        out[name] = (
            f"{cls.description} [role: {cls.role}; actions: {cls.action_type}; "
            f"plants: {', '.join(cls.plants)}; model: {model}]"
        )
    return out


__all__ = ["Policy", "available", "make"]
