"""Integration accuracy of BatchSim against a tight Radau solve (justifies the default step).

Usage: python benchmarks/accuracy.py

20 s on the slip plant at μ = 0.3 with torques held over 20 ms control steps: 5 s of equal
torques from 2.5 m/s, 1 s of strongly unequal torques (a spin with heavy slip), equal again.
Prints the final position error of RK4 (and explicit Euler) at several physics steps, and of
RK4 with the approximate RHS (SimParams.fast_rhs) at 1 ms.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import solve_ivp

from formation_env import BatchSim, SimParams, get_scenario
from formation_env.dynamics import slip

PROFILE = [(5.0, (0.2, 0.2)), (6.0, (6.0, -6.0)), (20.0, (0.2, 0.2))]


def _torque(t: float):
    return next((u for end, u in PROFILE if t < end - 1e-9), PROFILE[-1][1])


def simulate(physics_dt: float, integrator: str, fast_rhs: bool = False) -> np.ndarray:
    sim_params = SimParams(
        physics_dt=physics_dt, control_dt=0.02, integrator=integrator, fast_rhs=fast_rhs
    )
    scenario = get_scenario("paper_b_mu03").replace(sim=sim_params)
    sim = BatchSim(scenario)
    actions = np.zeros((1, 3, 2))
    for _ in range(1000):
        actions[0, 0] = _torque(sim.time[0])
        sim.step(actions)
    return sim.state[0, 0].copy()


def reference() -> np.ndarray:
    scenario = get_scenario("paper_b_mu03")
    robot, traction = scenario.robot, scenario.traction
    y = BatchSim(scenario).state[0, 0].copy()
    t0 = 0.0
    for end, u in PROFILE:
        sol = solve_ivp(
            lambda t, z, u=u: slip.derivatives(z, np.asarray(u), robot, traction, 0.3),
            (t0, end), y, method="Radau", rtol=1e-10, atol=1e-10,
        )  # fmt: skip
        y, t0 = sol.y[:, -1], end
    return y


def main() -> None:
    with warnings.catch_warnings():  # scipy's numerical Jacobian probes overflow harmlessly
        warnings.simplefilter("ignore", RuntimeWarning)
        ref = reference()
    print("final position error after 20 s vs Radau (rtol = atol = 1e-10):")
    for integrator, steps in (
        ("rk4", (0.5e-3, 1e-3, 2e-3, 5e-3, 10e-3)),
        ("euler", (0.1e-3, 1e-3)),
    ):
        for dt in steps:
            end = simulate(dt, integrator)
            err = np.hypot(*(end[:2] - ref[:2]))
            print(f"  {integrator:5s} dt = {dt * 1e3:4.1f} ms: {err * 1e3:10.4f} mm")
    exact, fast = simulate(1e-3, "rk4"), simulate(1e-3, "rk4", fast_rhs=True)
    err = np.hypot(*(fast[:2] - ref[:2]))
    print(f"  rk4 with fast_rhs, dt = 1.0 ms: {err * 1e3:10.4f} mm", end="")
    print(f" ({np.hypot(*(fast[:2] - exact[:2])) * 1e3:.2e} mm from the exact RHS)")


if __name__ == "__main__":
    main()
