"""Tier 1: the noise zeta of Eq. 27 (docs/design.md §7.3)."""

from __future__ import annotations

import numpy as np
import pytest

from components.contract import copy_state
from components.disturbance.component import Disturbance
from orchestrator.cosim.units import InProcessUnit

MASK = np.array([1.0, 1.0, 1.0, 0.0, 0.0])


def zeta(params, t, state=None):
    comp = Disturbance()
    state = comp.initial_state(params) if state is None else state
    return comp.outputs(t, state, {}, params)["zeta"]


def test_none_is_zero():
    p = Disturbance.make_params({"kind": "none"})
    for t in (0.0, 5.0, 10.5):
        np.testing.assert_array_equal(zeta(p, t), np.zeros(5))


def test_sinusoidal_paper_form():
    """Paper: 0.005 sin(5 pi t / Td), Td = 20 s, on the masked rows."""
    p = Disturbance.make_params({"kind": "sinusoidal"})
    for t in np.linspace(0, 20, 23):
        np.testing.assert_allclose(zeta(p, t), 0.005 * np.sin(5 * np.pi * t / 20) * MASK,
                                   atol=1e-18)


def test_sinusoidal_parameters():
    mask = np.array([0.0, 1.0, 0.0, 2.0, 0.0])
    p = Disturbance.make_params({"kind": "sinusoidal", "amplitude": 0.3, "frequency": 2.0,
                                 "mask": mask})
    t = 0.1
    np.testing.assert_allclose(zeta(p, t), 0.3 * np.sin(2 * np.pi * 2.0 * t) * mask, atol=1e-16)


def test_abrupt_value_and_window_edges():
    p = Disturbance.make_params({"kind": "abrupt", "amplitude": 0.04, "onset": 10.0,
                                 "duration": 1.0})
    on = 0.04 * MASK
    np.testing.assert_array_equal(zeta(p, 9.999), np.zeros(5))
    np.testing.assert_array_equal(zeta(p, np.nextafter(10.0, 0)), np.zeros(5))
    np.testing.assert_array_equal(zeta(p, 10.0), on)        # onset included
    np.testing.assert_array_equal(zeta(p, 10.5), on)
    np.testing.assert_array_equal(zeta(p, np.nextafter(11.0, 0)), on)
    np.testing.assert_array_equal(zeta(p, 11.0), np.zeros(5))  # onset + duration excluded
    np.testing.assert_array_equal(zeta(p, 0.0), np.zeros(5))


def gaussian_series(seed, n, sigma=0.001, mask=(1.0,) * 5):
    comp = Disturbance()
    params = Disturbance.make_params({"kind": "gaussian", "seed": seed, "sigma": sigma,
                                      "mask": mask})
    state = comp.initial_state(params)
    out = []
    for k in range(n):
        out.append(comp.outputs(k * 1e-3, state, {}, params)["zeta"])
        state = comp.advance(k * 1e-3, 1e-3, state, {}, params)
    return np.array(out)


def test_gaussian_deterministic_per_seed():
    np.testing.assert_array_equal(gaussian_series(7, 200), gaussian_series(7, 200))


def test_gaussian_differs_between_seeds():
    a, b = gaussian_series(1, 200), gaussian_series(2, 200)
    assert not np.any(a == b)


def test_gaussian_statistics():
    sigma, n = 0.02, 4000
    z = gaussian_series(3, n, sigma=sigma).reshape(-1)
    # 20000 samples: the std of the sample std is sigma / sqrt(2 N) ~ 0.5 %; of the mean,
    # sigma / sqrt(N) ~ 0.7 % of sigma. 5 sigma bounds.
    assert z.std() == pytest.approx(sigma, rel=0.025)
    assert abs(z.mean()) < 5 * sigma / np.sqrt(z.size)


def test_gaussian_fresh_sample_each_step_and_masked():
    z = gaussian_series(0, 50, mask=MASK)
    np.testing.assert_array_equal(z[:, 3:], 0.0)
    assert np.all(np.diff(z[:, 0]) != 0)


def test_state_copy_reproduces_the_sequence():
    comp = Disturbance()
    params = Disturbance.make_params({"kind": "gaussian", "seed": 11})
    state = comp.initial_state(params)
    for k in range(30):
        state = comp.advance(k * 1e-3, 1e-3, state, {}, params)
    saved = copy_state(state)

    def run(s):
        out = []
        for k in range(30, 60):
            out.append(comp.outputs(k * 1e-3, s, {}, params)["zeta"].copy())
            s = comp.advance(k * 1e-3, 1e-3, s, {}, params)
        return np.array(out)

    first = run(state)
    np.testing.assert_array_equal(run(saved), first)


def test_unit_get_set_state_reproduces():
    u = InProcessUnit("noise", Disturbance)
    u.setup(0.0, {"kind": "gaussian", "seed": 5})
    vrs = u.vrs(u.port_names("zeta"))
    for k in range(10):
        u.do_step(k * 1e-3, 1e-3)
    saved = u.get_state()

    def run():
        rows = []
        for k in range(10, 20):
            rows.append(u.get_real(vrs).copy())
            u.do_step(k * 1e-3, 1e-3)
        return np.array(rows)

    a = run()
    u.set_state(saved)
    np.testing.assert_array_equal(run(), a)


def test_parameter_checks():
    errs = Disturbance().check(Disturbance.make_params({"sigma": -1.0, "duration": -1.0,
                                                        "frequency": -1.0, "seed": -1}))
    for name in ("sigma", "duration", "frequency", "seed"):
        assert any(e.startswith(name) for e in errs), (name, errs)
