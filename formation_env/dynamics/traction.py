"""Pacejka magic-formula traction and its slope (docs/physics.md, paper B eq. 8).

f(S) = D sin(C atan(B S + E (atan(B S) − B S)))  (+ Sv = 0)

The formula is written once (:func:`make_pacejka`) and instantiated twice: over numpy's
functions for arrays, and over the kernel's compiled scalar functions (fast_math).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from formation_env.dynamics.fast_math import fast_atan, fast_sin
from formation_env.params import TractionParams


def make_pacejka(atan, sin):
    """The magic formula written once, over the given arctangent and sine (numpy's for arrays,
    the kernel's compiled ones for scalars)."""

    def pacejka(slip, stiffness, shape, curvature, peak):
        """Magic formula f(S) with B = stiffness, C = shape, E = curvature, D = peak (N)."""
        bs = stiffness * slip
        phi = bs + curvature * (atan(bs) - bs)
        return peak * sin(shape * atan(phi))

    return pacejka


pacejka = make_pacejka(np.arctan, np.sin)
pacejka_compiled = njit(cache=True, inline="always")(make_pacejka(fast_atan, fast_sin))


def pacejka_slope(slip, stiffness, shape, curvature, peak):
    """dF/dS = D C cos(C atan Φ)/(1 + Φ²) · B [1 − E + E/(1 + B² S²)] (N per unit slip)."""
    bs = stiffness * slip
    phi = bs + curvature * (np.arctan(bs) - bs)
    dphi = stiffness * (1.0 - curvature + curvature / (1.0 + bs * bs))
    return peak * shape * np.cos(shape * np.arctan(phi)) / (1.0 + phi * phi) * dphi


def magic_formula(slip: np.ndarray | float, shape: TractionParams, peak: np.ndarray | float):
    """Traction force (N) at slip ratio or slip angle ``slip`` for peak force ``peak`` = D (N).

    Arrays broadcast. ``shape`` supplies B, C, E.
    """
    return pacejka(
        np.asarray(slip, dtype=float), shape.stiffness, shape.shape, shape.curvature, peak
    )


def magic_formula_slope(slip: np.ndarray | float, shape: TractionParams, peak: np.ndarray | float):
    """dF/dS (N per unit slip) of :func:`magic_formula`; zero at the peak (S ≈ 0.18 for "dry")."""
    return pacejka_slope(
        np.asarray(slip, dtype=float), shape.stiffness, shape.shape, shape.curvature, peak
    )


def peak_slip(shape: TractionParams) -> float:
    """The slip at which f peaks: C atan Φ = π/2, solved for S by bisection on Φ(S)."""
    target = np.tan(np.pi / (2.0 * shape.shape)) if shape.shape > 1.0 else np.inf
    low, high = 0.0, 10.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        bs = shape.stiffness * mid
        phi = bs + shape.curvature * (np.arctan(bs) - bs)
        low, high = (mid, high) if phi < target else (low, mid)
    return 0.5 * (low + high)
