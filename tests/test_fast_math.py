"""The kernel's compiled atan/sin/cos against numpy (accuracy bar: a few ulps)."""

import numpy as np

from formation_env.dynamics import fast_math


def _samples(rng):
    return np.concatenate(
        [
            rng.normal(size=200_000),
            rng.normal(size=50_000) * 100,
            10.0 ** rng.uniform(-12, 5, size=50_000) * rng.choice([-1, 1], 50_000),
            np.linspace(-4, 4, 100_001),
            [0.0, -0.0, 0.41421356237309503, 2.414213562373095, 1e300, -1e300],
        ]
    )


def test_fast_atan_matches_numpy(rng):
    x = _samples(rng)
    got = fast_math.evaluate(x, "atan")[:, 0]
    expected = np.arctan(x)
    scale = np.maximum(np.abs(expected), 1e-300)
    assert np.max(np.abs(got - expected) / scale) < 4e-16


def test_fast_sincos_matches_numpy(rng):
    x = _samples(rng)
    x = x[np.abs(x) < 1e5]
    got = fast_math.evaluate(x, "sincos")
    # absolute error against values of magnitude <= 1 (relative near the zeros is ill-posed)
    assert np.max(np.abs(got[:, 0] - np.sin(x))) < 4e-16
    assert np.max(np.abs(got[:, 1] - np.cos(x))) < 4e-16
    small = np.abs(x) < 0.5
    rel = np.abs(got[small, 0] - np.sin(x[small])) / np.maximum(np.abs(np.sin(x[small])), 1e-300)
    assert rel.max() < 4e-16


def test_fast_sin_matches_numpy(rng):
    """sin alone (one polynomial on [−π/2, π/2] after a reduction by π), what the magic
    formula's sin(C atan Φ) uses: within 2 ulps of numpy, and a few ulps relative near the
    zeros at kπ (the reduction's three-part π)."""
    x = _samples(rng)
    x = np.concatenate([x[np.abs(x) < 1e5], np.pi * np.arange(-50, 51) + 1e-9])
    got = fast_math.evaluate(x, "sin")[:, 0]
    expected = np.sin(x)
    assert np.max(np.abs(got - expected)) < 4e-16
    assert np.max(np.abs(got - expected) / np.spacing(np.abs(expected))) <= 2.0
    near_zero = (np.abs(expected) < 0.5) & (expected != 0.0)
    rel = np.abs(got - expected)[near_zero] / np.abs(expected[near_zero])
    assert rel.max() < 1e-15
    assert not fast_math.evaluate(np.array([0.0, -0.0]), "sin")[:, 0].any()
    # the floats nearest kπ for large k: sin is ~1e-11 there, and the reduction must be exact
    near_pi = np.pi * rng.integers(1, 318_000, 20_000).astype(float)
    got, expected = fast_math.evaluate(near_pi, "sin")[:, 0], np.sin(near_pi)
    assert np.max(np.abs(got - expected) / np.spacing(np.abs(expected))) <= 2.0


def test_divide_is_the_correctly_rounded_quotient(rng):
    """Markstein's corrected product gives the division's own bits (the kernel relies on it
    for its 1/m, 1/I, 1/Iw rows); significands near 1 and 2 are the hard cases."""
    n = 400_000
    a = rng.uniform(-1, 1, n) * 10.0 ** rng.uniform(-8, 8, n)
    b = rng.uniform(0.5, 2, n) * 10.0 ** rng.uniform(-6, 6, n)
    near_one = np.ldexp(1 + rng.integers(0, 2**20, n) * 2.0**-52, rng.integers(-20, 20, n))
    near_two = np.ldexp(2 - rng.integers(1, 2**20, n) * 2.0**-52, rng.integers(-20, 20, n))
    numerators = np.concatenate([a, a, a, near_two, [0.0, -0.0, 1.0, 3.0]])
    denominators = np.concatenate([b, near_one, near_two, near_one, [3.0, 7.0, 3.0, 3.0]])
    got = fast_math.divide_all(numerators, denominators)
    assert np.array_equal(got.view(np.uint64), (numerators / denominators).view(np.uint64))


def test_the_approximate_functions_of_fast_rhs_are_within_their_stated_tolerance(rng):
    x = _samples(rng)
    got = fast_math.evaluate(x, "approx_atan")[:, 0]
    expected = np.arctan(x)
    assert np.max(np.abs(got - expected) / np.maximum(np.abs(expected), 1e-300)) < 2e-12
    x = x[np.abs(x) < 1e5]
    got = fast_math.evaluate(x, "approx_sincos")
    assert np.max(np.abs(got[:, 0] - np.sin(x))) < 1e-12
    assert np.max(np.abs(got[:, 1] - np.cos(x))) < 1e-12


def test_the_wide_sincos_gives_the_bits_of_fast_sincos(rng):
    x = _samples(rng)
    x = x[np.abs(x) < 1e5]
    a, b = fast_math.evaluate(x, "sincos"), fast_math.evaluate(x, "sincos_wide")
    assert np.array_equal(a.view(np.uint64), b.view(np.uint64))
