"""Tier 1: the desired paths (docs/design.md §7.3) and their analytic derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.path.component import DesiredPath

TD = 20.0


def make(shape: str, **over):
    comp = DesiredPath()
    params = DesiredPath.make_params({"shape": shape, **over})
    assert comp.check(params) == []
    state = comp.initial_state(params)
    return lambda t: comp.outputs(t, state, {}, params)


CIRCLE, CLOVER = make("circle"), make("clover")


@settings(max_examples=100, deadline=None)
@given(t=st.floats(0.01, TD - 0.01), shape=st.sampled_from(["circle", "clover"]))
def test_pd_dot_matches_central_differences(t, shape):
    f = CIRCLE if shape == "circle" else CLOVER
    h = 1e-5
    # error h^2 |Pd'''| / 6: |Pd'''| <= k (4 pi^2 / Td)^3 ~ 0.05 * 8 ~ 0.4 m/s^3 -> ~1e-11 m/s
    fd = (f(t + h)["Pd"] - f(t - h)["Pd"]) / (2 * h)
    np.testing.assert_allclose(f(t)["Pd_dot"], fd, atol=1e-9)


def test_circle_follows_design_formula():
    k, c = 0.05, np.array([0.0875, 0.0, 0.4362])
    for t in np.linspace(0, TD, 17):
        u = 2 * np.pi * np.sin(0.5 * np.pi * t / TD) ** 2
        want = [k * np.cos(u) - k + c[0], k * np.cos(np.pi / 6) * np.sin(u),
                k * np.sin(np.pi / 6) * np.sin(u) + c[2], 0.0, 1.11]
        np.testing.assert_allclose(CIRCLE(t)["Pd"], want, atol=1e-15)


def test_circle_start_and_rest():
    np.testing.assert_allclose(CIRCLE(0.0)["Pd"], [0.0875, 0.0, 0.4362, 0.0, 1.11], atol=1e-15)
    np.testing.assert_allclose(CIRCLE(TD)["Pd"][:3], [0.0875, 0.0, 0.4362], atol=1e-15)
    for t in (0.0, TD):
        np.testing.assert_allclose(CIRCLE(t)["Pd_dot"], 0.0, atol=1e-15)


def test_circle_is_a_circle_in_the_tilted_plane():
    k, tilt = 0.05, np.pi / 6
    centre = np.array([0.0875 - k, 0.0, 0.4362])
    normal = np.array([0.0, -np.sin(tilt), np.cos(tilt)])
    for t in np.linspace(0, TD, 41):
        rel = CIRCLE(t)["Pd"][:3] - centre
        assert np.linalg.norm(rel) == pytest.approx(k, abs=1e-15)
        assert rel @ normal == pytest.approx(0.0, abs=1e-15)


def test_circle_half_way_is_opposite():
    np.testing.assert_allclose(CIRCLE(TD / 2)["Pd"][:3], [0.0875 - 0.1, 0.0, 0.4362], atol=1e-15)


def test_clover_centre_and_formula():
    np.testing.assert_allclose(CLOVER(0.0)["Pd"], [0.0875, 0.0, 0.4362, 0.0, 1.11], atol=1e-15)
    np.testing.assert_allclose(CLOVER(TD)["Pd"][:3], [0.0875, 0.0, 0.4362], atol=1e-15)
    k = 0.05  # the component's default size; the clover is run with size = 0.02
    clover2 = make("clover", size=0.02)
    for t in np.linspace(0, TD, 13):
        a, b = 3 * np.pi * t / TD, np.pi * t / TD
        np.testing.assert_allclose(clover2(t)["Pd"][:3],
                                   [0.02 * np.sin(a) * np.cos(b) + 0.0875,
                                    0.02 * np.sin(a) * np.sin(b), 0.4362], atol=1e-15)
        assert abs(CLOVER(t)["Pd"][0] - 0.0875) <= k + 1e-15


def test_orientation_held_and_rate_zero():
    for f in (CIRCLE, CLOVER):
        for t in (0.0, 3.3, 17.0):
            out = f(t)
            np.testing.assert_array_equal(out["Pd"][3:], [0.0, 1.11])
            np.testing.assert_array_equal(out["Pd_dot"][3:], [0.0, 0.0])


def test_duration_check():
    errs = DesiredPath().check(DesiredPath.make_params({"duration": 0.0}))
    assert any("duration" in e for e in errs)
