"""KalmanZnnController: the estimator's algebra (analytic facts, hypothesis), the
component's first steps and checks, and its C twin against the Python, step by step.

Facts checked:
- one Kalman step with P = p I leaves the residual of that pair shrunk by 1/(1 + p|phi|^2)
  and P phi = p phi / (1 + p|phi|^2) (plus the drift), whatever J, phi and z;
- P stays symmetric positive definite;
- for a pose that is an affine map of the bellow lengths, Pa = c + J_true q, the
  excursions satisfy z = J_true phi exactly (the low-pass has unit DC gain), so the
  residual eps of J_true is 0, and without forgetting the estimate is the regularised
  least-squares fit, J_N - J_true = (J0 - J_true) (I + p0 sum phi phi')^-1;
- the steady excursion of a ramp of slope c is c h / (1 - exp(-h/T)) (about c T).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from components import REGISTRY, KalmanZnnController
from components.controllers import J0_DEFAULT
from components.kalman_znn_controller.component import kalman_step, smoothing
from components.robot.plant import Q0_PAPER
from tests.native_model import NativeModel, c_compiler, compile_model
from tests.unit.test_native_models import run_both, vec, worst_relative_error

CLS = KalmanZnnController
J_TRUE = np.array(J0_DEFAULT).reshape(5, 6)
finite = st.floats(-1, 1, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(J=arrays(np.float64, (5, 6), elements=st.floats(-30, 30)),
       phi=arrays(np.float64, 6, elements=st.floats(-1e-2, 1e-2)),
       z=arrays(np.float64, 5, elements=st.floats(-1e-1, 1e-1)),
       p=st.floats(1.0, 1e6), w=st.floats(0.0, 100.0))
def test_one_step_shrinks_the_residual_by_the_analytic_factor(J, phi, z, p, w):
    Jn, Pn = kalman_step(J, p * np.eye(6), phi, z, w)
    s = 1.0 + p * phi @ phi
    scale = np.abs(z).max() + np.abs(J).max() * np.abs(phi).sum() + 1e-300
    np.testing.assert_allclose(z - Jn @ phi, (z - J @ phi) / s, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(Pn @ phi, p * phi / s + w * phi, rtol=1e-9,
                               atol=1e-12 * p * np.abs(phi).max())
    assert np.array_equal(Pn, Pn.T)
    assert np.linalg.eigvalsh(Pn).min() > 0


@settings(max_examples=8, deadline=None)
@given(c=arrays(np.float64, 5, elements=finite), seed=st.integers(0, 2**32 - 1),
       T=st.sampled_from([0.05, 0.2, 1.0]), p0=st.sampled_from([1e2, 1e4, 1e6]))
def test_affine_pose_gives_zero_residual_and_the_least_squares_estimate(c, seed, T, p0):
    """Pa = c + J_true q: eps of J_true is 0 on any trajectory, and without forgetting the
    estimate is the regularised least-squares fit of exact data,
    J_N - J_true = (J0 - J_true) (I + p0 sum phi phi')^-1."""
    rng = np.random.default_rng(seed)
    comp = CLS()
    J0 = J_TRUE * (1 + 0.3 * rng.uniform(-1, 1, J_TRUE.shape))
    params = comp.make_params({"J0": J0.reshape(-1), "highpass_time": T, "drift": 0.0,
                               "p0": p0})
    state, h = comp.initial_state(params), 1e-3
    freq, phase = rng.uniform(0.5, 3.0, 6), rng.uniform(0, 2 * np.pi, 6)
    gram = np.zeros((6, 6))
    for k in range(1500):
        q = np.array(Q0_PAPER) + 0.01 * np.sin(2 * np.pi * freq * k * h + phase)
        inputs = {**CLS.default_inputs(), "q": q, "Pa": c + J_TRUE @ q}
        if k > 0:
            phi = q - state["ybar"][5:]
            gram += np.outer(phi, phi)
            if k % 100 == 1:  # eps of the true J: the affine fit is exact
                eps = comp.outputs(k * h, {**state, "J": J_TRUE}, inputs, params)["eps"]
                assert np.abs(eps).max() < 1e-10
        state = comp.advance(k * h, h, state, inputs, params)
    want = (J0 - J_TRUE) @ np.linalg.inv(np.eye(6) + p0 * gram)
    err = np.linalg.norm(state["J"] - J_TRUE - want)
    assert err <= 1e-6 * np.linalg.norm(J0 - J_TRUE)


@given(slope=st.floats(1e-4, 1e-1), T=st.floats(0.01, 0.5), h=st.sampled_from([1e-3, 1e-2]))
@settings(max_examples=15, deadline=None)
def test_ramp_excursion_is_its_analytic_steady_state(slope, T, h):
    comp = CLS()
    params = comp.make_params({"highpass_time": T, "update_jacobian": False})
    state = comp.initial_state(params)
    n = int(25 * T / h) + 10  # the start-up transient decays as exp(-n h / T): < 1e-10
    for k in range(n):
        q = np.full(6, 0.2) + slope * k * h
        inputs = {**CLS.default_inputs(), "q": q, "Pa": np.zeros(5)}
        state = comp.advance(k * h, h, state, inputs, params)
    q = np.full(6, 0.2) + slope * n * h
    phi = q - state["ybar"][5:]
    want = slope * h / smoothing(h, T)
    np.testing.assert_allclose(phi, want, rtol=1e-9)
    assert abs(want / (slope * T) - 1) < h / T  # c h / (1 - e^(-h/T)) = c T (1 + O(h/T))


def test_first_steps_and_rest():
    """k = 0: eps = 0 and no update; the J of a still arm does not move."""
    comp = CLS()
    params = comp.make_params()
    state = comp.initial_state(params)
    inputs = {**CLS.default_inputs(), "q": np.array(Q0_PAPER), "Pa": np.full(5, 0.3)}
    assert np.array_equal(comp.outputs(0.0, state, inputs, params)["eps"], np.zeros(5))
    for k in range(100):
        state = comp.advance(k * 1e-3, 1e-3, state, inputs, params)
    assert np.array_equal(state["J"], J_TRUE)
    # P grew by h w per step in every direction (no data)
    np.testing.assert_allclose(np.diag(state["P"]), params["p0"] + 99 * 1e-3 * params["drift"])


def test_gate_and_switch_stop_the_update():
    comp = CLS()
    rng = np.random.default_rng(1)
    for over in ({"update_jacobian": False}, {"dq_min": 1.0}):
        params = comp.make_params(over)
        state = comp.initial_state(params)
        for k in range(200):
            inputs = {**CLS.default_inputs(), "q": 0.2 + 1e-3 * rng.standard_normal(6),
                      "Pa": 1e-3 * rng.standard_normal(5)}
            state = comp.advance(k * 1e-3, 1e-3, state, inputs, params)
        assert np.array_equal(state["J"], J_TRUE), over


def test_command_low_pass_is_first_order():
    """A step of the law's command reaches 1 - exp(-2 pi fc t) of itself."""
    comp, fc, h = CLS(), 2.0, 1e-3
    params = comp.make_params({"command_cutoff": fc, "update_jacobian": False})
    state = comp.initial_state(params)
    inputs = {**CLS.default_inputs(), "q": np.array(Q0_PAPER), "Pd": np.full(5, 1e-3)}
    v = comp.law(0.0, state, inputs, params)
    first = comp.outputs(0.0, state, inputs, params)["qdot"]
    assert np.array_equal(first, v)  # k = 0: nothing to filter from
    # from rest: start the filter at 0 and check the first-order response
    state = {**state, "qdot_f": np.zeros(6), "h_cmd": h}
    for k in range(1, 201):
        out = comp.outputs(k * h, state, inputs, params)["qdot"]
        state = comp.advance(k * h, h, state, inputs, params)
        np.testing.assert_allclose(out, v * (1 - np.exp(-2 * np.pi * fc * k * h)), rtol=1e-9)


@pytest.mark.parametrize("name, value", [("highpass_time", 0.0), ("p0", -1.0),
                                         ("drift", math.nan), ("dq_min", -1e-3),
                                         ("command_cutoff", -1.0)])
def test_check_names_the_parameter(name, value):
    errs = CLS().check(CLS.make_params({name: value}))
    assert len(errs) == 1 and errs[0].startswith(f"{name} = ")


def test_registered_and_causal():
    assert REGISTRY["KalmanZnnController"] is CLS
    names = {p.name for p in CLS.ports}
    assert not names & {"Pa_dot", "Pa_ddot", "qdot_eps"}
    assert set(CLS.port("eps").depends_on) == {"Pa", "q"}
    assert "q" not in CLS.port("qdot").depends_on


# --- the C twin ----------------------------------------------------------------------
native = pytest.mark.skipif(c_compiler() is None, reason="no C compiler")
SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return compile_model(CLS, tmp_path_factory.mktemp("native_kalman"))


@st.composite
def kalman_case(draw):
    J0 = J_TRUE * (1 + draw(vec(30, -0.2, 0.2)).reshape(5, 6))
    smin = np.linalg.svd(J0.reshape(5, 6), compute_uv=False)[-1]
    params = {
        "J0": J0.reshape(-1), "gamma": draw(st.floats(0.5, 20)),
        "activation": draw(st.sampled_from(["laf", "psaf"])),
        "p": draw(st.sampled_from([3, 5])), "xi": draw(st.floats(2, 6)),
        "update_jacobian": draw(st.booleans()),
        "sigma_min": smin * draw(st.sampled_from([0.5, 1.5])),
        "damping": draw(st.sampled_from([0.0, 1e-3, 0.5])),
        "highpass_time": draw(st.sampled_from([0.005, 0.2, 1.0])),
        "p0": draw(st.sampled_from([1.0, 1e4, 1e7])),
        "drift": draw(st.sampled_from([0.0, 2e4, 1e6])),
        "dq_min": draw(st.sampled_from([0.0, 1e-6, 1e-3])),
        "command_cutoff": draw(st.sampled_from([0.0, 0.5, 20.0])),
    }
    steps = draw(st.lists(st.floats(1e-4, 1e-2), min_size=8, max_size=8))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    q0, q1 = np.array(Q0_PAPER) + draw(vec(6, -0.02, 0.02)), draw(vec(6, -0.05, 0.05))
    c, noise = draw(vec(5, -0.3, 0.3)), draw(st.sampled_from([0.0, 1e-4]))
    inputs = []
    for k in range(9):
        q = q0 + q1 * t[k] + 0.01 * np.sin(5 * t[k] + np.arange(6))
        # not affine in q: an exactly affine pose with J0 = J_TRUE leaves eps as roundoff
        pa = c + J_TRUE @ q + 0.5 * np.sin(30 * q[:5]) + noise * draw(vec(5, -1, 1))
        inputs.append({"q": q, "Pa": pa, "Pd": pa + draw(vec(5, -1e-2, 1e-2)),
                       "Pd_dot": draw(vec(5, -0.01, 0.01)), "zeta": draw(vec(5, -1e-3, 1e-3))})
    return params, inputs, steps


@native
@SETTINGS
@given(case=kalman_case())
def test_native_twin_matches_python(lib, case):
    params, inputs, steps = case
    trajectories = run_both(CLS, lib, params, inputs, steps)
    worst, where = worst_relative_error(trajectories)
    assert worst < 1e-9, where


@native
@SETTINGS
@given(T=st.sampled_from([-1.0, 0.0, 0.2, math.inf, math.nan]),
       p0=st.sampled_from([0.0, 1e4, math.nan]), drift=st.sampled_from([-1.0, 0.0, 2e4]),
       dq=st.sampled_from([-1.0, 0.0]), fc=st.sampled_from([-1.0, 0.0, math.nan, 3.0]),
       gamma=st.sampled_from([-1.0, 5.0]))
def test_native_check_messages(lib, T, p0, drift, dq, fc, gamma):
    params = CLS.make_params({"highpass_time": T, "p0": p0, "drift": drift, "dq_min": dq,
                              "command_cutoff": fc, "gamma": gamma})
    m = NativeModel(CLS, lib)
    try:
        m.set_all(params)
        assert m.check() == CLS().check(params)
    finally:
        m.close()


@native
def test_native_refuses_a_command_cutoff_above_nyquist(lib):
    params = CLS.make_params({"command_cutoff": 600.0})
    m = NativeModel(CLS, lib)
    try:
        m.set_all(params)
        m.init()
        with pytest.raises(ValueError) as exc:
            CLS().advance(0.0, 1e-3, CLS().initial_state(params), CLS.default_inputs(), params)
        assert m.advance(1e-3) != 0
        assert m.lib.drv_errors(m.handle).decode().strip() == str(exc.value)
    finally:
        m.close()
