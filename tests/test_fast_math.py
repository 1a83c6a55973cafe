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
