"""The sliding-mode followers' law (``itvsmc``, ``smc``: baselines/sliding_mode.py) compiled:
one call per step, per formation and follower in scalar code on the view's measurement
buffers. Same formulas and the same order of operations as the numpy form, which
tests/test_sliding_mode_compiled.py keeps as the reference (agreement to 1e-12).
"""

from __future__ import annotations

import math

from numba import njit

from formation_env.geometry_compiled import lpsi_drift
from formation_env.measure import BEARING, DISTANCE, FORWARD_SPEED, RELATIVE_HEADING, TURN_RATE

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def sliding_mode_step(motion, errors, parents, desired_distance, desired_bearing, offset,
                      elapsed, control_dt, p_a, p_b, p_c, t_f, gain, layer, integral, bounds,
                      error, surface, command, clipped):  # fmt: skip
    """One step of the law into ``error``, ``surface``, ``command`` (before the clip) and
    ``clipped`` (all (B, F, 2)); ``integral`` (B, F, 2) advances by e·Δt after use. With
    e = (l − l_d, wrap(ψ − ψ_d)), τ the time since reset, s = e + C∫e + 1(τ < t_f)(A τ + B),
    w = −F − C e − 1(τ < t_f) A − K sat(s/Φ), (v, ω) = (cos γ w1 − l sin γ w2,
    (sin γ w1 + l cos γ w2)/L), F the drift of the direct leader's broadcast (v_K, ω_K)."""
    batch, followers = errors.shape[0], errors.shape[1]
    for b in range(batch):
        tau = elapsed[b]
        for f in range(followers):
            k = parents[f + 1]
            l, psi = errors[b, f, DISTANCE], errors[b, f, BEARING]
            e1 = l - desired_distance[f]
            e2 = math.pi - ((math.pi - (psi - desired_bearing[f])) % _TWO_PI)
            v_k, w_k = motion[b, k, FORWARD_SPEED], motion[b, k, TURN_RATE]
            drift = lpsi_drift(l, psi, v_k, w_k, offset)
            w = [0.0, 0.0]
            for c in range(2):
                e = e1 if c == 0 else e2
                shifting = tau < t_f[b, f, c]
                s = e + p_c[b, f, c] * integral[b, f, c]
                if shifting:
                    s += p_a[b, f, c] * tau + p_b[b, f, c]
                sat = min(max(s / layer[b, f, c], -1.0), 1.0)
                value = -drift[c] - p_c[b, f, c] * e
                if shifting:
                    value -= p_a[b, f, c]
                w[c] = value - gain[b, f, c] * sat
                error[b, f, c] = e
                surface[b, f, c] = s
                integral[b, f, c] += e * control_dt
            gamma = errors[b, f, RELATIVE_HEADING]
            cos_g, sin_g = math.cos(gamma), math.sin(gamma)
            command[b, f, 0] = cos_g * w[0] - l * sin_g * w[1]
            command[b, f, 1] = (sin_g * w[0] + l * cos_g * w[1]) / offset
            for c in range(2):
                clipped[b, f, c] = min(max(command[b, f, c], -bounds[c]), bounds[c])
