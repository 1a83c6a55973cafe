"""The compiled twins of :mod:`formation_env.geometry` used on the hot path: the angle wrap
and the size-and-shape Procrustes distance d_P of a batch of formations, in scalar numba code
(tests/test_outcome.py and tests/test_geometry.py compare them with the numpy reference).

Part of the core's geometry layer: the simulator, the measurement and the step outcome import
it; it imports nothing of the project.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def wrap(angle):
    """geometry.wrap_angle for one float: (−π, π], values in range unchanged (bit-exact)."""
    if -_PI < angle <= _PI:
        return angle
    wrapped = _PI - (_PI - angle) % _TWO_PI
    return wrapped + _TWO_PI if wrapped <= -_PI else wrapped


@njit(cache=True, inline="always")
def lpsi_drift(distance, bearing, leader_speed, leader_turn_rate, leader_offset):
    """geometry.lpsi_drift for one follower: F = (−v_L cos ψ − L_L ω_L sin ψ,
    (v_L sin ψ − L_L ω_L cos ψ)/l − ω_L), the drift of ż = G u + F from the leader's motion."""
    cos_psi, sin_psi = math.cos(bearing), math.sin(bearing)
    spin = leader_offset * leader_turn_rate
    return (-leader_speed * cos_psi - spin * sin_psi,
            (leader_speed * sin_psi - spin * cos_psi) / distance - leader_turn_rate)  # fmt: skip


@njit(cache=True)
def procrustes(point, heading, parents, desired_distance, desired_bearing):
    """(B,) size-and-shape Procrustes distance between the look-ahead points (B, R, 2) and the
    desired formation built down the tree from the leader's point with the parents' actual
    headings (geometry.desired_formation), m."""
    batch, robots = point.shape[0], point.shape[1]
    out = np.empty(batch)
    desired = np.empty((robots, 2))
    for b in range(batch):
        for j in range(robots):  # P_j = P_0 + the offsets of every follower from j up to 0
            x, y, node = point[b, 0, 0], point[b, 0, 1], j
            while node != 0:
                angle = heading[b, parents[node]] + desired_bearing[node - 1]
                x += desired_distance[node - 1] * math.cos(angle)
                y += desired_distance[node - 1] * math.sin(angle)
                node = parents[node]
            desired[j, 0], desired[j, 1] = x, y
        mean_x = mean_y = mean_u = mean_v = 0.0
        for j in range(robots):
            mean_x += point[b, j, 0]
            mean_y += point[b, j, 1]
            mean_u += desired[j, 0]
            mean_v += desired[j, 1]
        mean_x, mean_y = mean_x / robots, mean_y / robots
        mean_u, mean_v = mean_u / robots, mean_v / robots
        real = imaginary = 0.0  # <y, x> with the landmarks as complex numbers
        for j in range(robots):
            x0, x1 = point[b, j, 0] - mean_x, point[b, j, 1] - mean_y
            y0, y1 = desired[j, 0] - mean_u, desired[j, 1] - mean_v
            real += y0 * x0 + y1 * x1
            imaginary += y0 * x1 - y1 * x0
        magnitude = math.hypot(real, imaginary)
        c, s = (real / magnitude, imaginary / magnitude) if magnitude > 0.0 else (1.0, 0.0)
        squared = 0.0  # the residual |x − e^{iα} y|, exact near 0
        for j in range(robots):
            x0, x1 = point[b, j, 0] - mean_x, point[b, j, 1] - mean_y
            y0, y1 = desired[j, 0] - mean_u, desired[j, 1] - mean_v
            squared += (x0 - (c * y0 - s * y1)) ** 2 + (x1 - (s * y0 + c * y1)) ** 2
        out[b] = math.sqrt(squared)
    return out
