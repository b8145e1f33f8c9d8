"""Tier 1: the activation functions (Eqs. 22, 23)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.znn.activation import activation, laf, psaf

xs = st.floats(-50.0, 50.0, allow_nan=False)
ps = st.sampled_from([3, 5, 7])
xis = st.floats(2.0, 10.0)


def psaf_paper(x: float, p: int, xi: float) -> float:
    """Eq. 23 as printed."""
    if abs(x) >= 1:
        return x**p
    return ((1 + np.exp(-xi)) / (1 - np.exp(-xi))) * (1 - np.exp(-xi * x)) / (1 + np.exp(-xi * x))


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-3.0, 3.0), p=ps, xi=xis)
def test_psaf_equals_eq23(x, p, xi):
    assert float(psaf(x, p, xi)) == pytest.approx(psaf_paper(x, p, xi), rel=1e-12, abs=1e-15)


@settings(max_examples=200, deadline=None)
@given(x=xs, p=ps, xi=xis)
def test_psaf_odd(x, p, xi):
    assert float(psaf(-x, p, xi)) == pytest.approx(-float(psaf(x, p, xi)), rel=1e-14, abs=1e-300)


@settings(max_examples=200, deadline=None)
@given(x=xs, p=ps, xi=xis)
def test_psaf_sign_preserving(x, p, xi):
    assert np.sign(psaf(x, p, xi)) == np.sign(x)


@settings(max_examples=100, deadline=None)
@given(x=st.lists(xs, min_size=2, max_size=50), p=ps, xi=xis)
def test_psaf_monotone(x, p, xi):
    x = np.sort(np.array(x))
    y = psaf(x, p, xi)
    assert np.all(np.diff(y) >= 0)


@settings(max_examples=200, deadline=None)
@given(x=st.floats(1.0, 50.0), p=ps, xi=xis)
def test_psaf_power_beyond_one(x, p, xi):
    assert float(psaf(x, p, xi)) == pytest.approx(x**p, rel=1e-15)
    assert float(psaf(-x, p, xi)) == pytest.approx(-(x**p), rel=1e-15)


@pytest.mark.parametrize("p", [3, 5])
@pytest.mark.parametrize("xi", [2.0, 3.0, 8.0])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_psaf_continuous_at_one(p, xi, side):
    """Both branches give +-1 at |x| = 1: left and right limits agree with the value."""
    at = float(psaf(side, p, xi))
    assert at == side
    for eps in (1e-6, 1e-9, 1e-12):
        inside = float(psaf(side * (1 - eps), p, xi))
        outside = float(psaf(side * (1 + eps), p, xi))
        # slopes: p outside, xi / sinh(xi) * ... <= xi inside; so |jump| <= max(p, xi) eps
        assert abs(inside - at) <= max(p, xi) * eps * 1.01
        assert abs(outside - at) <= p * eps * 1.01


def test_psaf_vectorised_and_zero():
    x = np.array([-2.0, -0.5, 0.0, 0.5, 2.0])
    y = psaf(x, 3, 3.0)
    assert y.shape == x.shape and y[2] == 0.0
    np.testing.assert_allclose(y[[0, 4]], [-8.0, 8.0])


def test_psaf_no_overflow_for_large_arguments():
    with np.errstate(all="raise"):
        y = psaf(np.array([-1e3, -0.999, 0.999, 1e3]), 3, 10.0)
    assert np.all(np.isfinite(y))


@settings(max_examples=100, deadline=None)
@given(x=xs)
def test_laf_identity(x):
    assert float(laf(x)) == x
    assert float(activation("laf", np.array(x), 3, 3.0)) == x


def test_activation_dispatch():
    x = np.array([-1.5, -0.3, 0.2, 1.2])
    np.testing.assert_array_equal(activation("laf", x, 3, 3.0), x)
    np.testing.assert_array_equal(activation("psaf", x, 5, 4.0), psaf(x, 5, 4.0))
