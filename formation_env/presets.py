"""Named scenarios: one per reference experiment (docs/reproduction.md), plus ``random``."""

from __future__ import annotations

import math

from formation_env.params import SimParams
from formation_env.scenario import FollowerStart, Friction, IcePatches, Randomization, Scenario

# Paper B: plant and controllers at 1 kHz, physics RK4 at 1 ms, T = 25 s, no broken-formation stop.
_PAPER_B = dict(
    sim=SimParams(physics_dt=1e-3, control_dt=1e-3),
    path={"name": "l_shape", "corner": 10.0},
    leader_speed=2.5,
    leader_start=(0.0, 0.0, 0.0),
    follower_start=(FollowerStart(x=-4.0, y=4.0), FollowerStart(x=-4.0, y=-4.0)),
    parents=(0, 0),
    desired_distance=(5.0, 5.0),
    desired_bearing=(3 * math.pi / 4, -3 * math.pi / 4),
    episode_length=25.0,
    formation_broken_distance=None,
    leader_policy="leader_io",
)

# Paper A: kinematic unicycles, 1 ms, T = 90 s, leader on the sinusoid from (3, 2, 0) under
# Kanayama's law; initial conditions are (l0, ψ0) with θ_F(0) = θ_L(0); coincident desired
# slots, so collision termination is off.
_PAPER_A = dict(
    plant="kinematic",
    sim=SimParams(physics_dt=1e-3, control_dt=1e-3),
    path={"name": "sinusoid", "x0": 3.0, "speed_x": 0.5},
    leader_speed=0.0,
    leader_start=(3.0, 2.0, 0.0),
    parents=(0, 0, 0),
    episode_length=90.0,
    formation_broken_distance=None,
    collision_radius=None,
    leader_policy="kanayama",
)


def path_family(spline_seeds: range, turn_angles: tuple[float, ...], corner: float) -> tuple:
    """The leader path family as data: seeded random splines and L-shapes with the given
    corner angles (rad, left positive), all starting at the origin heading +x."""
    splines = tuple({"name": "random_spline", "seed": seed} for seed in spline_seeds)
    corners = tuple(
        {"name": "l_shape", "corner": corner, "turn_angle": angle} for angle in turn_angles
    )
    return splines + corners


TRAINING_PATHS = path_family(range(0, 16), (0.4, -0.4, 0.7, -0.7, 1.0, -1.0, 1.3, -1.3), 10.0)
"""Training: spline seeds 0–15 and L corners of ±0.4, ±0.7, ±1.0, ±1.3 rad at x = 10 m."""
HELD_OUT_PATHS = path_family(range(1000, 1016), (0.55, -0.55, 0.85, -0.85, 1.15, -1.15), 12.0)
"""Held out (disjoint): spline seeds 1000–1015 and L corners of ±0.55, ±0.85, ±1.15 rad at
x = 12 m."""

OUT_OF_FAMILY_PATHS = (
    {"name": "figure_eight", "size": 8.0},
    {"name": "figure_eight", "size": 12.0},
    {"name": "sinusoid", "amplitude": 2.0, "wavenumber": 0.3, "slope": 0.0, "offset": 0.0,
     "x0": 0.0},
    {"name": "sinusoid", "amplitude": 3.0, "wavenumber": 0.2, "slope": 0.0, "offset": 0.0,
     "x0": 0.0},
    *({"name": "random_spline", "seed": seed, "max_turn": 0.9, "spacing": 4.0}
      for seed in range(2000, 2008)),
    {"name": "l_shape", "corner": 8.0, "turn_angle": 1.5},
    {"name": "l_shape", "corner": 8.0, "turn_angle": -1.5},
)  # fmt: skip
"""Out of the training family: path kinds it never draws (figure eights, sinusoids), splines
with sharper turns (max_turn 0.9 against 0.6) and L corners of ±1.5 rad (training: ≤ 1.3)."""

_TRAINING_RANDOMIZATION = dict(
    mu_range=(0.25, 0.8),
    leader_speed_range=(1.0, 2.5),
    mass_scale=0.1,
    position_noise=0.5,
    heading_noise=0.1,
)
_TRAINING_ICE = IcePatches(count=(0, 2), radius=(1.0, 3.0), mu=(0.1, 0.25),
                           region=(5.0, 40.0, -20.0, 20.0))  # fmt: skip
"""Ice discs of the ``random_ice`` training family: up to two per episode, milder and smaller
than out_of_family's (μ 0.05–0.15, radius 1.5–4 m, up to three)."""
_OUT_OF_FAMILY = dict(
    mu_range=(0.12, 1.0),  # training: 0.25-0.8
    leader_speed_range=(0.6, 2.8),  # training: 1.0-2.5
    mass_scale=0.25,  # training: 0.1
    position_noise=0.8,
    heading_noise=0.2,
    ice_patches=IcePatches(count=(0, 3), radius=(1.5, 4.0), mu=(0.05, 0.15),
                           region=(5.0, 40.0, -20.0, 20.0)),  # training: random_ice's milder discs
)  # fmt: skip
_FAMILY = dict(
    plant="slip",
    sim=SimParams(physics_dt=1e-3, control_dt=0.02),
    friction=Friction(mu=0.5),
    path={"name": "random_spline", "seed": 0},
)


def _presets() -> dict[str, Scenario]:
    return {
        "paper_b_no_slip": Scenario(name="paper_b_no_slip", plant="rigid", **_PAPER_B),
        "paper_b_mu07": Scenario(
            name="paper_b_mu07", plant="slip", friction=Friction(mu=0.7), **_PAPER_B
        ),
        "paper_b_mu03": Scenario(
            name="paper_b_mu03", plant="slip", friction=Friction(mu=0.3), **_PAPER_B
        ),
        "paper_a_case1": Scenario(
            name="paper_a_case1",
            follower_start=tuple(
                FollowerStart(l=l0, psi=psi0, heading=0.0, speed=0.0)
                for l0, psi0 in ((5.0, 0.9), (3.1, 0.51), (1.5, 0.7))
            ),
            desired_distance=(3.0, 3.0, 3.0),
            desired_bearing=(0.5, 0.5, 0.5),
            **_PAPER_A,
        ),
        "paper_a_case2": Scenario(
            name="paper_a_case2",
            follower_start=(FollowerStart(l=1.5, psi=0.7, heading=0.0, speed=0.0),) * 3,
            desired_distance=(3.0, 4.0, 5.0),
            desired_bearing=(0.5, 0.6, 0.9),
            **_PAPER_A,
        ),
        "random": Scenario(
            name="random",
            randomization=Randomization(paths=TRAINING_PATHS, **_TRAINING_RANDOMIZATION),
            **_FAMILY,
        ),
        "random_ice": Scenario(
            name="random_ice",
            randomization=Randomization(
                paths=TRAINING_PATHS, ice_patches=_TRAINING_ICE, **_TRAINING_RANDOMIZATION
            ),
            **_FAMILY,
        ),
        "held_out": Scenario(
            name="held_out",
            randomization=Randomization(paths=HELD_OUT_PATHS, **_TRAINING_RANDOMIZATION),
            **_FAMILY,
        ),
        "out_of_family": Scenario(
            name="out_of_family",
            desired_distance=(3.5, 6.5),
            desired_bearing=(2.6, -2.0),
            follower_start=(FollowerStart(x=-3.0, y=2.0), FollowerStart(x=-3.0, y=-6.0)),
            randomization=Randomization(paths=OUT_OF_FAMILY_PATHS, **_OUT_OF_FAMILY),
            **_FAMILY,
        ),
    }


DESCRIPTIONS = {
    "paper_b_no_slip": "paper B example 1 (B1): no-slip dynamic WMRs on the L-shape, V formation",
    "paper_b_mu07": "paper B example 2 (B2): wheel slip, mu = 0.7",
    "paper_b_mu03": "paper B examples 3-4 (B3, B4): wheel slip, mu = 0.3",
    "paper_a_case1": "paper A case 1 (A1, A3): 3 kinematic followers, distinct starts, one slot",
    "paper_a_case2": "paper A case 2 (A2): 3 kinematic followers, one start, distinct slots",
    "random": "training family: slip plant; mu 0.25-0.8, leader path, speed, masses, starts drawn",
    "random_ice": "training family as random, with up to two ice discs (mu 0.1-0.25) drawn "
    "per reset",
    "held_out": "test family: as random, on a disjoint set of leader paths (evaluate on this)",
    "out_of_family": "generalisation test: path kinds, mu, speeds, masses, formation and ice "
    "patches outside the training family",
}


def available() -> dict[str, str]:
    """Preset name → one-line description."""
    return dict(DESCRIPTIONS)


def get(name: str) -> Scenario:
    """The preset called ``name``; a path to a .yaml/.yml/.json file loads that scenario."""
    presets = _presets()
    if name in presets:
        return presets[name]
    if name.endswith((".yaml", ".yml", ".json")):
        return Scenario.load(name)
    raise ValueError(f"unknown scenario {name!r}; valid presets: {sorted(presets)}")
