"""The three plants against independent computations (docs/physics.md)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from formation_env.dynamics import kinematic, quantities, rigid, slip
from formation_env.dynamics import traction as traction_model
from formation_env.params import GRAVITY


def test_rigid_matches_the_v0_phidot_lagrangian_form(robot, rng):
    """(SᵀMS)ν̇ + SᵀMṠν = τ against the textbook form written in (v0, φ̇):
    (M + 2Iw/r²) v̇0 − M d φ̇² = (τ1 + τ2)/r,  (I + M d² + 2 Iw b²/r²) φ̈ + M d v0 φ̇ = b(τ1 − τ2)/r."""
    M, I, Iw = robot.mass, robot.inertia, robot.wheel_inertia
    r, b, d = robot.wheel_radius, robot.half_axle, robot.com_offset
    state = rng.normal(size=(50, 5)) * [3, 3, 2, 20, 20]
    torque = rng.uniform(-10, 10, size=(50, 2))
    deriv = rigid.derivatives(state, torque, robot)
    v0, turn = quantities.wheel_unicycle(state, robot)
    v0_dot = r * (deriv[:, 3] + deriv[:, 4]) / 2
    turn_dot = r * (deriv[:, 3] - deriv[:, 4]) / (2 * b)
    lhs_v = (M + 2 * Iw / r**2) * v0_dot - M * d * turn**2
    lhs_w = (I + M * d**2 + 2 * Iw * b**2 / r**2) * turn_dot + M * d * v0 * turn
    np.testing.assert_allclose(lhs_v, (torque[:, 0] + torque[:, 1]) / r, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(lhs_w, b * (torque[:, 0] - torque[:, 1]) / r, rtol=1e-10, atol=1e-9)
    # q̇ = S ν: the centre of mass moves as v0 along the heading plus d φ̇ across it.
    heading = state[:, 2]
    expected_x = v0 * np.cos(heading) - d * turn * np.sin(heading)
    np.testing.assert_allclose(deriv[:, 0], expected_x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(deriv[:, 2], turn, rtol=1e-12, atol=1e-12)


def test_slip_forces_at_rolling_are_zero_and_body_is_force_free(robot, traction):
    """Pure rolling, no lateral motion: zero slip, zero traction, zero accelerations."""
    state = quantities.rolling_state(1.0, 2.0, 0.4, 2.5, "slip", robot)
    deriv = slip.derivatives(state, np.zeros(2), robot, traction, 0.7)
    np.testing.assert_allclose(deriv[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(quantities.slip_ratios(state, robot, traction), 0.0, atol=1e-15)
    assert abs(quantities.slip_angle(state, robot, traction)) < 1e-15


def test_slip_newton_equations_by_hand(robot, traction):
    """One state with longitudinal and lateral slip, forces from paper B's eq. 3–8 by hand."""
    phi, vx, vy, phi_dot, w1, w2 = 0.3, 2.0, 0.5, 0.4, 24.0, 19.0
    state = np.array([0.0, 0.0, phi, vx, vy, phi_dot, w1, w2])
    tau = np.array([3.0, -1.0])
    mu = 0.5
    r, b, d, M = robot.wheel_radius, robot.half_axle, robot.com_offset, robot.mass
    v0 = vx * np.cos(phi) + vy * np.sin(phi)
    eta = -vx * np.sin(phi) + vy * np.cos(phi) - d * phi_dot
    forces = []
    for w, v in ((w1, v0 + b * phi_dot), (w2, v0 - b * phi_dot)):
        forces.append(traction_force((r * w - v) / max(abs(v), 0.2), mu * M * GRAVITY / 2))
    f3 = -traction_force(np.arctan2(eta, max(abs(v0), 0.2)), mu * M * GRAVITY)
    f1, f2 = forces
    expected = [
        (f1 + f2) * np.cos(phi) / M - f3 * np.sin(phi) / M,
        (f1 + f2) * np.sin(phi) / M + f3 * np.cos(phi) / M,
        ((f1 - f2) * b - f3 * d) / robot.inertia,
        (tau[0] - r * f1) / robot.wheel_inertia,
        (tau[1] - r * f2) / robot.wheel_inertia,
    ]
    np.testing.assert_allclose(slip.derivatives(state, tau, robot, traction, mu)[3:], expected)


def traction_force(s, peak, B=10.0, C=1.9, E=0.97):
    return peak * np.sin(C * np.arctan(B * s - E * (B * s - np.arctan(B * s))))


def test_magic_formula_slope_peak_and_symmetry(traction):
    s = np.linspace(-1, 1, 2001)
    force = traction_model.magic_formula(s, traction, 100.0)
    slope = traction_model.magic_formula_slope(s, traction, 100.0)
    np.testing.assert_allclose(force, traction_force(s, 100.0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(slope[1:-1], np.gradient(force, s)[1:-1], rtol=2e-3, atol=5.0)
    np.testing.assert_allclose(force, -force[::-1], atol=1e-12)  # odd
    peak = traction_model.peak_slip(traction)
    assert 0.15 < peak < 0.21  # the dry shape's peak longitudinal slip ≈ 0.18
    assert abs(traction_model.magic_formula_slope(peak, traction, 100.0)) < 1e-6
    assert traction_model.magic_formula(peak, traction, 100.0) == pytest.approx(100.0, rel=1e-9)
    assert abs(s[np.argmax(force)] - peak) <= 1e-3


def _piecewise(rhs, y0, schedule, method, **kw):
    """Integrate rhs(t, y, u) through (t_end, u) pieces with solve_ivp, restarting at each."""
    t0, y = 0.0, np.asarray(y0, dtype=float)
    for t_end, u in schedule:
        sol = solve_ivp(lambda t, z, u=u: rhs(z, u), (t0, t_end), y, method=method, **kw)
        assert sol.success, sol.message
        t0, y = t_end, sol.y[:, -1]
    return y


L_SHAPE_TORQUES = [(4.0, (0.3, 0.3)), (4.9, (2.0, -1.0)), (10.0, (0.2, 0.2))]
"""An open-loop 'L-shape' torque profile: straight, a left turn of about 90°, straight."""


def test_slip_plant_tends_to_the_rigid_plant_as_mu_grows(robot, traction):
    """With μ → ∞ the slip model converges to the no-slip model (1 cm after 10 s)."""
    rigid0 = quantities.rolling_state(0.0, 0.0, 0.0, 2.5, "rigid", robot)
    slip0 = quantities.rigid_to_slip(rigid0, robot)

    def rigid_rhs(z, u):
        return rigid.derivatives(z, np.array(u), robot)

    def slip_rhs(z, u):
        return slip.derivatives(z, np.array(u), robot, traction, 1000.0)

    end_rigid = _piecewise(rigid_rhs, rigid0, L_SHAPE_TORQUES, "RK45", rtol=1e-10, atol=1e-10)
    end_slip = _piecewise(slip_rhs, slip0, L_SHAPE_TORQUES, "Radau", rtol=1e-8, atol=1e-9)
    turned = end_rigid[2]
    assert 1.0 < turned < 2.2  # the profile really turns (≈ 90°)
    gap = np.hypot(*(end_slip[:2] - end_rigid[:2]))
    assert gap < 0.01, gap
    # ... and at paper B's μ = 0.3 the same torques give a visibly different path.
    end_03 = _piecewise(
        lambda z, u: slip.derivatives(z, np.array(u), robot, traction, 0.3),
        slip0, L_SHAPE_TORQUES, "Radau", rtol=1e-8, atol=1e-9,
    )  # fmt: skip
    assert np.hypot(*(end_03[:2] - end_rigid[:2])) > 0.05


def test_kinematic_exact_step_matches_a_tight_ode_solve(robot, rng):
    for _ in range(20):
        pose = rng.normal(size=3)
        v, omega = rng.uniform(-3, 3), rng.choice([0.0, 1e-7, rng.uniform(-4, 4)])
        dt = rng.uniform(0.001, 2.0)
        exact = np.array(kinematic.exact_step(*pose, v, omega, dt))
        sol = solve_ivp(
            lambda t, z, u=(v, omega): kinematic.derivatives(z, u, robot),
            (0, dt), pose, rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        np.testing.assert_allclose(exact, sol.y[:, -1], atol=1e-9)


def test_kinematic_commands_are_clipped(robot):
    deriv = kinematic.derivatives(np.zeros(3), [10.0, -10.0], robot)
    np.testing.assert_allclose(deriv, [robot.speed_max, 0.0, -robot.turn_rate_max])


@pytest.mark.parametrize("plant", ["kinematic", "rigid", "slip"])
def test_look_ahead_motion_is_consistent_with_finite_differences(plant, robot, traction, rng):
    state = quantities.rolling_state(0.5, -1.0, 0.7, 1.5, plant, robot)
    if plant == "slip":
        state = state + np.array([0, 0, 0, 0.1, -0.2, 0.3, 1.0, -2.0])
    command = np.array([1.5, 0.6])
    torque = np.array([2.0, -1.0])

    def derivative(z):
        if plant == "kinematic":
            return kinematic.derivatives(z, command, robot)
        if plant == "rigid":
            return rigid.derivatives(z, torque, robot)
        return slip.derivatives(z, torque, robot, traction, 0.7)

    def motion(z):
        return quantities.look_ahead_motion(z, derivative(z), plant, robot, command)

    h = 1e-6
    forward = state + h * derivative(state)  # Euler steps are enough for a first derivative
    backward = state - h * derivative(state)
    p, v, a = motion(state)
    np.testing.assert_allclose((motion(forward)[0] - motion(backward)[0]) / (2 * h), v, rtol=1e-6)
    np.testing.assert_allclose(
        (motion(forward)[1] - motion(backward)[1]) / (2 * h), a, rtol=1e-4, atol=1e-5
    )
    np.testing.assert_allclose(
        p, state[:2] + robot.look_ahead * np.array([np.cos(0.7), np.sin(0.7)])
    )


def test_rigid_to_slip_state_rolls_without_slip(robot, traction, rng):
    rigid_state = rng.normal(size=(10, 5)) * [1, 1, 2, 10, 10]
    slip_state = quantities.rigid_to_slip(rigid_state, robot)
    np.testing.assert_allclose(quantities.slip_ratios(slip_state, robot, traction), 0, atol=1e-12)
    np.testing.assert_allclose(quantities.slip_angle(slip_state, robot, traction), 0, atol=1e-12)
    np.testing.assert_allclose(quantities.slip_to_rigid(slip_state), rigid_state)
    np.testing.assert_allclose(
        slip.derivatives(slip_state, np.zeros(2), robot, traction, 0.5)[..., :3],
        rigid.derivatives(rigid_state, np.zeros(2), robot)[..., :3],
        atol=1e-12,
    )
