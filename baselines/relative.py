"""Derivatives of the l-ψ outputs from the relative position ρ = P_F − P_K and its derivatives.

With l = |ρ| and β = atan2(ρ) (so ψ = β − θ_K), differentiating l² = ρ·ρ and l² β̇ = ρ × ρ̇:
    l̇ = ρ·ρ̇ / l                          β̇ = ρ×ρ̇ / l²
    l̈ = (|ρ̇|² + ρ·ρ̈ − l̇²) / l            β̈ = (ρ×ρ̈ − 2 l l̇ β̇) / l²
    l⃛ = (3 ρ̇·ρ̈ + ρ·ρ⃛ − 3 l̇ l̈) / l       β⃛ = (ρ̇×ρ̈ + ρ×ρ⃛ − 2(l̇² + l l̈) β̇ − 4 l l̇ β̈) / l²
Each highest derivative is J ρ^(k) + remainder with J = [ρᵀ/l ; ρ⊥ᵀ/l²], ρ⊥ = (−ρ_y, ρ_x),
det J = 1/l: the only singularity is l → 0, guarded by a floor on l (``min_distance``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


class Relative(NamedTuple):
    distance: np.ndarray  # l (floored)
    distance_rate: np.ndarray  # l̇
    bearing_rate: np.ndarray  # β̇ (absolute bearing of ρ)
    jacobian: np.ndarray  # (..., 2, 2) J


def relative(rho: np.ndarray, rho_dot: np.ndarray, min_distance: float) -> Relative:
    l = np.maximum(np.linalg.norm(rho, axis=-1), min_distance)
    l_dot = dot(rho, rho_dot) / l
    beta_dot = cross(rho, rho_dot) / l**2
    perp = np.stack([-rho[..., 1], rho[..., 0]], axis=-1)
    jacobian = np.stack([rho / l[..., None], perp / (l**2)[..., None]], axis=-2)
    return Relative(l, l_dot, beta_dot, jacobian)


def second_remainder(rel: Relative, rho_dot: np.ndarray) -> np.ndarray:
    """(l̈, β̈) − J ρ̈."""
    l, l_dot, beta_dot = rel.distance, rel.distance_rate, rel.bearing_rate
    return np.stack([(dot(rho_dot, rho_dot) - l_dot**2) / l, -2 * l_dot * beta_dot / l], axis=-1)


def second(rel: Relative, rho_dot: np.ndarray, rho_ddot: np.ndarray) -> np.ndarray:
    """(l̈, β̈)."""
    return np.einsum("...ij,...j->...i", rel.jacobian, rho_ddot) + second_remainder(rel, rho_dot)


def third_remainder(rel: Relative, rho_dot: np.ndarray, rho_ddot: np.ndarray) -> np.ndarray:
    """(l⃛, β⃛) − J ρ⃛."""
    l, l_dot, beta_dot = rel.distance, rel.distance_rate, rel.bearing_rate
    l_ddot, beta_ddot = np.moveaxis(second(rel, rho_dot, rho_ddot), -1, 0)
    return np.stack(
        [
            (3 * dot(rho_dot, rho_ddot) - 3 * l_dot * l_ddot) / l,
            (
                cross(rho_dot, rho_ddot)
                - 2 * (l_dot**2 + l * l_ddot) * beta_dot
                - 4 * l * l_dot * beta_ddot
            )
            / l**2,
        ],
        axis=-1,
    )
