"""What the reproduction's two broadcast timing choices cost (docs/controllers.md).

Usage: python benchmarks/broadcast_timing.py

The followers act on the same view as the leader, so what the leader broadcasts is measured
under what it HELD over the last control step:

1. its look-ahead acceleration (and turn acceleration) is the one under the torque it applied
   last step, not the torque it applies now (one step stale when its torque changes). Exact
   variant: the leader's row of the view re-measured under its new torque. Run on B1 (no slip,
   ``leader_io`` + ``lpsi_io``), where the slip-unaware followers feed the leader's
   acceleration forward.
2. the slip-sensitive followers (``lpsi_slip``) differentiate two consecutive broadcasts of the
   leader's acceleration to get its jerk. Exact variant: the leader broadcasts its jerk, the
   time derivative of its acceleration along its own motion under the torque it holds
   (a finite difference along the plant's right-hand side, h = 1e-6 s). Run on B4 (μ = 0.3,
   ``leader_slip`` + ``lpsi_slip``).

Prints d_P at 20 s and 25 s and the corner peak for each variant and the relative change
(about a minute on 2 cores).
"""

from __future__ import annotations

import dataclasses

import numpy as np

import baselines
from baselines.lpsi import LPsiSlip
from formation_env import measure
from formation_env.dynamics import slip
from formation_env.observe import formation_view, measurement_buffers
from formation_env.presets import get
from formation_env.sim import BatchSim

H = 1e-6  # s, the finite-difference step of the exact jerk


class BroadcastJerk(LPsiSlip):
    """``lpsi_slip`` reading the leader's jerk from a broadcast instead of differencing."""

    broadcast: tuple[np.ndarray, np.ndarray] | None = None

    def _leader_jerk(self, view):
        if self.broadcast is None:  # as reproduced: consecutive broadcasts
            return super()._leader_jerk(view)
        jerk, turn_jerk = self.broadcast
        parents = view.parents[1:]
        return jerk[:, parents], turn_jerk[:, parents]


def _remeasured(sim: BatchSim, torque: np.ndarray | None = None, full_state=None):
    """(motion, errors) of ``sim`` measured under another held torque and/or state."""
    arrays = sim.arrays
    if torque is not None:
        arrays = arrays._replace(applied_torque=torque)
    if full_state is not None:
        arrays = arrays._replace(state=full_state)
    motion, errors = measurement_buffers(sim)
    measure.measure(arrays, motion, errors)
    return motion, errors


def _fresh_leader_view(sim: BatchSim, view, leader_torque: np.ndarray):
    """The view with the leader's row measured under the torque it applies now."""
    torque = np.array(sim.applied_torque)
    bound = sim.scenario.robot.torque_max
    torque[:, 0] = np.clip(leader_torque[:, 0], -bound, bound)
    fresh, _ = _remeasured(sim, torque=torque)
    motion = np.array(view.motion)
    motion[:, 0] = fresh[:, 0]
    return dataclasses.replace(view, motion=motion)


def _exact_jerk(sim: BatchSim, view) -> tuple[np.ndarray, np.ndarray]:
    """(B, R, 2) look-ahead jerk and (B, R) turn jerk of every robot under the held torque."""
    s = sim.scenario
    rate = slip.derivatives(sim.state, sim.applied_torque, s.robot, s.traction, sim.mu)
    ahead = np.array(sim.full_state)
    ahead[..., : rate.shape[-1]] += H * rate
    motion, _ = _remeasured(sim, full_state=ahead)
    acc = measure.LOOK_AHEAD_ACCELERATION
    jerk = (motion[..., acc : acc + 2] - view.motion[..., acc : acc + 2]) / H
    turn = measure.TURN_ACCELERATION
    return jerk, (motion[..., turn] - view.motion[..., turn]) / H


def run(preset: str, leader_name: str, followers, variant: str) -> dict[str, float]:
    scenario = get(preset)
    leader = baselines.make(leader_name, scenario=scenario)
    types = [leader.action_type] + [followers.action_type] * scenario.num_followers
    sim = BatchSim(scenario, batch_size=1, action_types=types)
    view = formation_view(sim)
    leader.reset(view)
    followers.reset(view)
    actions = np.zeros((1, scenario.num_robots, 2))
    distortion = np.empty(scenario.max_steps)
    for k in range(scenario.max_steps):
        actions[:, :1] = leader.act(view)
        seen = view
        if variant == "fresh_acceleration":
            seen = _fresh_leader_view(sim, view, actions[:, :1])
        elif variant == "broadcast_jerk":
            followers.broadcast = _exact_jerk(sim, view)
        actions[:, 1:] = followers.act(seen)
        sim.step(actions)
        view = formation_view(sim)
        distortion[k] = sim.shape_distortion()[0]
    per_second = round(1.0 / scenario.sim.control_dt)
    return {
        "d_P(20)": float(distortion[20 * per_second - 1]),
        "d_P(25)": float(distortion[-1]),
        "peak after 2 s": float(distortion[2 * per_second :].max()),  # the corner's
    }


def main() -> None:
    cases = [
        ("B1 leader acceleration", "paper_b_no_slip", "leader_io",
         lambda: baselines.make("lpsi_io"), "fresh_acceleration"),
        ("B4 leader jerk", "paper_b_mu03", "leader_slip", BroadcastJerk, "broadcast_jerk"),
    ]  # fmt: skip
    for title, preset, leader, follower, exact in cases:
        base = run(preset, leader, follower(), "as_reproduced")
        other = run(preset, leader, follower(), exact)
        print(f"{title}: as reproduced {base}; {exact} {other}")
        for key in base:
            change = (other[key] - base[key]) / base[key]
            print(f"  {key}: {base[key]:.6g} -> {other[key]:.6g} m ({change:+.2%})")


if __name__ == "__main__":
    main()
