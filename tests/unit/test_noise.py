"""The counter-based generator: a pure function of (seed, step, index) with the right
distribution. (Bitwise equality with the C twin: tests/integration/test_native_fmus.py.)"""

from __future__ import annotations

import math

import numpy as np

from components import noise


def test_pure_function_of_its_key():
    assert noise.gauss(3, 10, 2) == noise.gauss(3, 10, 2)
    keys = [(s, k, j) for s in range(3) for k in range(20) for j in range(5)]
    assert len({noise.bits(*key) for key in keys}) == len(keys)
    assert noise.bits(-1, 0, 0) == noise.bits(2**64 - 1, 0, 0)  # two's complement, as in C


def test_uniform_open_interval_and_flat():
    u = np.array([noise.uniform(7, k, j) for k in range(4000) for j in range(5)])
    assert u.min() > 0.0 and u.max() < 1.0
    hist, _ = np.histogram(u, bins=10, range=(0, 1))
    expected = u.size / 10
    chi2 = float(((hist - expected) ** 2 / expected).sum())
    assert chi2 < 27.9  # 9 degrees of freedom, p = 0.001


def test_gauss_moments_and_independence():
    z = np.array([[noise.gauss(11, k, j) for j in range(5)] for k in range(8000)])
    n = z.size
    assert abs(z.mean()) < 5 / math.sqrt(n)
    assert abs(z.std() - 1.0) < 5 / math.sqrt(2 * n)
    # fourth moment of a normal is 3 (std of the estimate ~ sqrt(96 / n))
    assert abs((z ** 4).mean() - 3.0) < 5 * math.sqrt(96 / n)
    corr = np.corrcoef(z.T)  # rows (index) uncorrelated
    assert np.all(np.abs(corr[~np.eye(5, dtype=bool)]) < 5 / math.sqrt(z.shape[0]))
    lag = np.corrcoef(z[:-1, 0], z[1:, 0])[0, 1]  # steps uncorrelated
    assert abs(lag) < 5 / math.sqrt(z.shape[0])


def test_gauss_vector_is_gauss_per_index():
    v = noise.gauss_vector(5, 9, 4, offset=2)
    assert v.tolist() == [noise.gauss(5, 9, j) for j in range(2, 6)]
