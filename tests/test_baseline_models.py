"""The affine torque models the model-based laws invert, against the plants themselves."""

import numpy as np

from baselines import models, relative
from formation_env.dynamics import quantities, rigid, slip


def test_rigid_acceleration_is_the_no_slip_plant(robot, rng):
    for _ in range(20):
        state = rng.normal(size=5) * [1, 1, 2, 15, 15]
        torque = rng.uniform(-10, 10, size=2)
        deriv = rigid.derivatives(state, torque, robot)
        _, _, expected = quantities.look_ahead_motion(state, deriv, "rigid", robot)
        motion = quantities.kinematics(state, "rigid", robot)
        model = models.rigid_acceleration(
            motion.heading, motion.forward_speed, motion.turn_rate, robot
        )
        np.testing.assert_allclose(model.gain @ torque + model.drift, expected, atol=1e-10)


def _slip_state(rng):
    state = np.zeros(8)
    state[2] = rng.uniform(-3, 3)
    heading = state[2]
    speed, side = rng.uniform(0.5, 3), rng.normal() * 0.3
    state[3:5] = speed * np.array([np.cos(heading), np.sin(heading)]) + side * np.array(
        [-np.sin(heading), np.cos(heading)]
    )
    state[5] = rng.normal() * 0.8
    state[6:8] = speed / 0.098 * (1 + rng.normal(size=2) * 0.15)
    return state


def _terms(state, robot, traction, mu):
    motion = quantities.kinematics(state, "slip", robot)
    return models.slip_jerk(
        motion.heading, motion.velocity, motion.turn_rate, state[6:8], np.asarray(mu),
        robot, traction,
    )  # fmt: skip


def test_slip_acceleration_and_jerk_match_the_slip_plant(robot, traction, rng):
    """P̈ equals the plant's; P⃛ and v̈0 equal central differences along the plant's flow."""
    mu = 0.5
    for _ in range(20):
        state = _slip_state(rng)
        torque = rng.uniform(-5, 5, size=2)
        flow = slip.derivatives(state, torque, robot, traction, mu)
        _, _, acceleration = quantities.look_ahead_motion(state, flow, "slip", robot)
        terms = _terms(state, robot, traction, mu)
        np.testing.assert_allclose(terms.acceleration, acceleration, rtol=1e-9, atol=1e-9)
        h = 1e-6

        def acc_at(z, torque=torque):
            return quantities.look_ahead_motion(
                z, slip.derivatives(z, torque, robot, traction, mu), "slip", robot
            )[2]

        def v0_dot_at(z):
            return _terms(z, robot, traction, mu).forward_acceleration

        jerk_fd = (acc_at(state + h * flow) - acc_at(state - h * flow)) / (2 * h)
        jerk = terms.jerk.gain @ torque + terms.jerk.drift
        np.testing.assert_allclose(jerk, jerk_fd, rtol=1e-5, atol=1e-4)
        v0_ddot_fd = (v0_dot_at(state + h * flow) - v0_dot_at(state - h * flow)) / (2 * h)
        v0_ddot = terms.speed_acceleration.gain @ torque + terms.speed_acceleration.drift
        np.testing.assert_allclose(v0_ddot[0], v0_ddot_fd, rtol=1e-5, atol=1e-4)


def test_torque_gain_vanishes_at_peak_slip(robot, traction):
    from formation_env.dynamics.traction import peak_slip

    state = quantities.rolling_state(0, 0, 0, 2.0, "slip", robot)
    state[6] = 2.0 * (1 + peak_slip(traction)) / robot.wheel_radius
    terms = _terms(state, robot, traction, 0.3)
    assert abs(terms.torque_gain[0]) < 1e-6 * terms.torque_gain_at_zero_slip[0]
    assert terms.torque_gain[1] > 0.9 * terms.torque_gain_at_zero_slip[1]


def test_damped_inverse_is_exact_far_from_the_peak_and_bounded_at_it():
    rows = np.array([[1.0, 2.0], [0.5, -1.0]])
    gain, zero = np.array([3.0, 4.0]), np.array([3.0, 4.0])
    wanted = np.array([1.0, -2.0])
    torque = models.damped_torques(rows, gain, zero, wanted, 1e-9)
    np.testing.assert_allclose(rows @ (gain * torque), wanted, rtol=1e-12)
    at_peak = models.damped_torques(rows, np.array([0.0, 4.0]), zero, wanted, 0.05)
    assert np.isfinite(at_peak).all() and at_peak[0] == 0.0


def test_relative_output_derivatives_match_finite_differences(rng):
    """l and β along a polynomial ρ(t): the closed forms of baselines.relative vs differences."""
    coeffs = rng.normal(size=(4, 2)) * [[4], [2], [1], [0.5]]
    coeffs[0] += [3.0, 2.0]

    def rho(t, k=0):
        poly = [np.polynomial.Polynomial(coeffs[:, i]).deriv(k) for i in range(2)]
        return np.array([poly[0](t), poly[1](t)])

    def outputs(t):
        r = rho(t)
        return np.array([np.hypot(*r), np.unwrap([np.arctan2(r[1], r[0])])[0]])

    t0, h = 0.3, 1e-3
    rel = relative.relative(rho(t0), rho(t0, 1), 1e-6)
    samples = np.array([outputs(t0 + k * h) for k in (-2, -1, 0, 1, 2)])
    samples[:, 1] = np.unwrap(samples[:, 1])
    first = (samples[3] - samples[1]) / (2 * h)
    second = (samples[3] - 2 * samples[2] + samples[1]) / h**2
    third = (samples[4] - 2 * samples[3] + 2 * samples[1] - samples[0]) / (2 * h**3)
    np.testing.assert_allclose([rel.distance_rate, rel.bearing_rate], first, rtol=1e-4)
    np.testing.assert_allclose(relative.second(rel, rho(t0, 1), rho(t0, 2)), second, rtol=1e-4)
    z3 = rel.jacobian @ rho(t0, 3) + relative.third_remainder(rel, rho(t0, 1), rho(t0, 2))
    np.testing.assert_allclose(z3, third, rtol=1e-3, atol=1e-4)
