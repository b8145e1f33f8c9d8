"""The loop-margin tools of docs/noise.md (orchestrator.studies.noise) against analytic
facts: a sampled integrator L = k h / (z - 1) crosses over at w_c with
2 sin(w_c h / 2) = k h and has the phase margin 90 deg - w_c h / 2; a first-order lag
takes atan(w_c tau) more; a one-step impulse response is the identity; PSAF's slope."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.znn.activation import activation
from orchestrator.studies.noise import PSAF_SLOPE, impulse_response, loop_response, margins

W = np.logspace(-2, np.log10(np.pi / 1e-3) - 1e-3, 20000)


@settings(max_examples=30, deadline=None)
@given(k=st.floats(0.5, 50.0), tau=st.sampled_from([0.0, 0.005, 0.02, 0.1]))
def test_integrator_and_lag_margins_are_analytic(k, tau):
    h = 1e-3
    m = margins(W, loop_response(W, k, h, tau=tau))
    wc = m["crossover_rad_s"]
    # |k h / (e^{jwh} - 1)| = k h / (2 sin(w h / 2)), times 1 / |1 + j w tau|
    mag = k * h / (2 * math.sin(wc * h / 2)) / math.hypot(1, wc * tau)
    assert mag == pytest.approx(1, rel=1e-3)
    pm = 90 - math.degrees(wc * h / 2) - math.degrees(math.atan(wc * tau))
    assert m["phase_margin_deg"] == pytest.approx(pm, abs=0.05)
    if tau == 0:
        assert m["gain_margin_db"] is None  # the phase reaches -180 deg only at Nyquist


def test_one_step_impulse_is_the_identity_and_a_delay_is_a_phase():
    w = np.array([1.0, 10.0, 100.0])
    np.testing.assert_allclose(impulse_response(w, np.array([1.0])), 1.0)
    g = np.array([0.0, 0.0, 1.0])  # two steps later
    np.testing.assert_allclose(impulse_response(w, g), np.exp(-2j * w * 1e-3))


def test_psaf_slope_is_the_activation_s():
    x = 1e-7
    assert activation("psaf", np.array([x]), 3, 3.0)[0] / x == pytest.approx(PSAF_SLOPE,
                                                                             rel=1e-6)
