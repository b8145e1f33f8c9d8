"""Tier 1: the causal ZNN (sampled Pa and q only) and its estimator, on analytic signals."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components import CabinRobot, DesiredPath, Disturbance, PneumaticCabinRobot, ZnnController
from components.causal_znn_controller import CausalZnnController
from components.causal_znn_controller.estimator import (
    backward_difference,
    lowpass_sos,
    lowpass_start,
    lowpass_step,
    second_difference,
)
from components.contract import Kind, copy_state
from orchestrator.cosim.master import Master
from orchestrator.cosim.units import InProcessUnit
from orchestrator.run.session import summarize
from tests.paper_loop import CAUSAL_WIRING, PAPER_WIRING, connect
from tests.unit.test_znn import well_conditioned_j

RNG = np.random.default_rng(2026)
coef = st.floats(-10, 10, allow_nan=False)
steps = st.floats(1e-4, 1e-1)


def poly(c, t):
    """sum c_i t^i and its first two derivatives."""
    c = np.asarray(c, dtype=float)
    p = np.polynomial.Polynomial(c)
    return p(t), p.deriv(1)(t), p.deriv(2)(t)


# --- the estimator on polynomials ------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(st.lists(coef, min_size=2, max_size=2), st.floats(-5, 5), steps)
def test_backward_difference_exact_for_degree_1(c, t0, h):
    x0, d0, _ = poly(c, t0)
    x1, _, _ = poly(c, t0 - h)
    assert backward_difference(np.array([x0]), np.array([x1]), h)[0] == pytest.approx(
        d0, rel=1e-9, abs=1e-9 * (1 + abs(x0)) / h)


@settings(max_examples=200, deadline=None)
@given(st.lists(coef, min_size=3, max_size=3), st.floats(-5, 5), steps)
def test_backward_difference_of_degree_2_is_the_midpoint_rate(c, t0, h):
    """The known lag: for a quadratic, (x(t) - x(t - h))/h = x'(t - h/2) exactly."""
    x0, _, _ = poly(c, t0)
    x1, _, _ = poly(c, t0 - h)
    _, d_mid, _ = poly(c, t0 - h / 2)
    _, d0, _ = poly(c, t0)
    got = backward_difference(np.array([x0]), np.array([x1]), h)[0]
    scale = 1e-9 * (1 + abs(x0) + abs(x1)) / h
    assert got == pytest.approx(d_mid, abs=scale)
    # and it is not the rate at t itself: the two differ by |c2| h, checked where that gap
    # stands clear of the rounding scale
    if abs(c[2]) * h > 20 * scale:
        assert abs(got - d0) > 10 * scale


@settings(max_examples=200, deadline=None)
@given(st.lists(coef, min_size=3, max_size=3), st.floats(-5, 5), steps, steps)
def test_second_difference_exact_for_degree_2_at_any_spacing(c, t0, h1, h2):
    xs = [poly(c, t)[0] for t in (t0, t0 - h1, t0 - h1 - h2)]
    got = second_difference(*(np.array([x]) for x in xs), h1, h2)[0]
    scale = 1e-9 * (1 + sum(map(abs, xs))) / (h1 * min(h1, h2))
    assert got == pytest.approx(2 * c[2], abs=scale)


@settings(max_examples=200, deadline=None)
@given(st.lists(coef, min_size=4, max_size=4), st.floats(-5, 5), steps)
def test_second_difference_of_degree_3_lags_one_step(c, t0, h):
    """Constant step: the central second difference at t - h, exact up to degree 3."""
    xs = [poly(c, t)[0] for t in (t0, t0 - h, t0 - 2 * h)]
    got = second_difference(*(np.array([x]) for x in xs), h, h)[0]
    assert got == pytest.approx(poly(c, t0 - h)[2], abs=1e-9 * (1 + sum(map(abs, xs))) / h**2)


# --- the component ---------------------------------------------------------------------
def make(**over):
    comp = CausalZnnController()
    params = CausalZnnController.make_params(over)
    assert comp.check(params) == []
    return comp, params, comp.initial_state(params)


def inputs(**over):
    d = {k: np.zeros(n) for k, n in (("Pd", 5), ("Pd_dot", 5), ("Pa", 5), ("zeta", 5),
                                      ("q", 6))}
    d.update({k: np.asarray(v, dtype=float) for k, v in over.items()})
    return d


def test_no_plant_derivative_ports_or_feedthrough():
    names = {p.name for p in CausalZnnController.ports}
    assert not names & {"Pa_dot", "Pa_ddot"}
    assert {"Pa_dot", "Pa_ddot"} <= {p.name for p in ZnnController.ports}
    for p in CausalZnnController.ports_of(Kind.OUTPUT):
        assert set(p.depends_on) <= {"Pd", "Pd_dot", "Pa", "zeta", "q"}, p.name
    assert CausalZnnController.port("eps").depends_on == ("Pa", "q")
    assert CausalZnnController.port("qdot").depends_on == ZnnController.port("qdot").depends_on


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3) | st.just(float("nan")), min_size=10, max_size=10))
def test_garbage_plant_derivatives_change_nothing(garbage):
    """Extra Pa_dot/Pa_ddot values (even NaN) are never read."""
    J = well_conditioned_j()
    comp, params, state = make(J0=J.reshape(-1))
    extra = {"Pa_dot": np.array(garbage[:5]), "Pa_ddot": np.array(garbage[5:])}
    a, b = copy_state(state), copy_state(state)
    for k in range(4):
        ins = inputs(Pd=np.full(5, 1e-3 * k), Pd_dot=np.ones(5) * 1e-2, Pa=np.full(5, 1e-4 * k),
                     q=0.2 + 1e-5 * k**2 * np.arange(6))
        oa = comp.outputs(k * 1e-3, a, ins, params)
        ob = comp.outputs(k * 1e-3, b, {**ins, **extra}, params)
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
        a = comp.advance(k * 1e-3, 1e-3, a, ins, params)
        b = comp.advance(k * 1e-3, 1e-3, b, {**ins, **extra}, params)
    np.testing.assert_array_equal(a["J"], b["J"])
    assert not np.array_equal(a["J"], J)  # the update did run


def _drive(comp, params, state, J_true, q_of_t, h, n, J_plant=None):
    """Feed Pa = J_plant q(t_k), q(t_k) at t_k = k h; returns (states, eps per tick)."""
    J_plant = J_true if J_plant is None else J_plant
    states, eps = [state], []
    for k in range(n):
        t = k * h
        q = q_of_t(t)
        ins = inputs(Pa=J_plant @ q, q=q)
        eps.append(comp.outputs(t, state, ins, params)["eps"])
        state = comp.advance(t, h, state, ins, params)
        states.append(state)
    return states, np.array(eps)


def test_first_steps_and_the_paired_update_on_a_quadratic():
    """Linear plant Pa = J q with a quadratic q(t): the estimates are exact (rate at the
    midpoint of the last interval, acceleration constant), so eps_k is J (qdot_m) - J0 qdot_m,
    no update runs before three samples, and each update is eq26_step of the exact values."""
    h, J_true = 1e-3, well_conditioned_j()
    J0 = J_true + 0.1 * RNG.standard_normal((5, 6))
    a, b = RNG.standard_normal(6) * 1e-2, RNG.standard_normal(6) * 1e-2
    c = RNG.uniform(0.15, 0.25, 6)

    def q_of_t(t):
        return c + a * t + 0.5 * b * t * t

    comp, params, state = make(J0=J0.reshape(-1), activation="laf")
    states, eps = _drive(comp, params, state, J_true, q_of_t, h, 4)
    np.testing.assert_array_equal(eps[0], 0.0)  # one sample: no rate
    np.testing.assert_array_equal(states[1]["J"], J0)  # k = 0: no update
    np.testing.assert_array_equal(states[2]["J"], J0)  # k = 1: no acceleration yet
    qdot_mid = a + b * (1 - 0.5) * h  # q'(t_1 - h/2)
    np.testing.assert_allclose(eps[1], (J_true - J0) @ qdot_mid, rtol=1e-6, atol=1e-12)
    for k in (2, 3):
        Jk = states[k]["J"]
        qm = a + b * (k - 0.5) * h
        want = ZnnController.eq26_step(Jk, h, J_true @ qm, J_true @ b, qm, b, params)
        np.testing.assert_allclose(states[k + 1]["J"], want, rtol=1e-6, atol=1e-9)
        assert not np.allclose(states[k + 1]["J"], Jk)


def test_checks_name_the_filter_parameters():
    comp = CausalZnnController()
    for name, value in (("filter_cutoff", -1.0), ("filter_cutoff", float("nan")),
                        ("filter_order", 0), ("filter_order", 9)):
        errs = comp.check(CausalZnnController.make_params({name: value}))
        assert len(errs) == 1 and errs[0].startswith(f"{name} ="), errs
    assert comp.check(CausalZnnController.make_params({"gamma": 0.0}))  # ZNN checks kept


# --- the low-pass ------------------------------------------------------------------------
def _gain(fc, order, f, h=1e-3, settle=0.5, periods=4):
    """Steady-state amplitude ratio at f (Hz): RMS over whole periods after ``settle`` s."""
    sos = lowpass_sos(fc, order, h)
    per = int(round(1 / (f * h)))
    n0 = int(round(settle / h))
    t = np.arange(n0 + periods * per) * h
    x = np.sin(2 * np.pi * f * t)
    zi = lowpass_start(sos, np.zeros(1))
    y = np.empty(t.size)
    for k in range(t.size):
        yk, zi = lowpass_step(sos, zi, x[k:k + 1])
        y[k] = yk[0]
    return np.sqrt(2 * np.mean(y[n0:] ** 2))


@pytest.mark.parametrize("order", [1, 2, 4])
def test_lowpass_dc_gain_one_from_the_first_sample(order):
    sos = lowpass_sos(10.0, order, 1e-3)
    x = RNG.uniform(-1, 1, 11)
    zi = lowpass_start(sos, x)
    for _ in range(50):
        y, zi = lowpass_step(sos, zi, x)
        np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 4])
def test_lowpass_minus_3db_at_cutoff_and_attenuates_above(order):
    fc = 20.0
    assert _gain(fc, order, fc / 10) == pytest.approx(1.0, abs=0.01)
    assert _gain(fc, order, fc) == pytest.approx(1 / np.sqrt(2), rel=0.02)
    # at 10 fc at most the analogue Butterworth gain 1/sqrt(1 + 10^(2n)) (the bilinear
    # transform only adds attenuation towards Nyquist)
    assert _gain(fc, order, 10 * fc) <= 1.02 / np.sqrt(1 + 10.0 ** (2 * order))


def test_lowpass_rejects_cutoff_above_nyquist():
    with pytest.raises(ValueError, match="Nyquist"):
        lowpass_sos(500.0, 2, 1e-3)


def test_filter_state_is_explicit_and_restores():
    """The delay line is in the component state: a pickled copy of the state continues
    exactly like the original (what the FMU's get/set/serialise state relies on)."""
    h = 1e-3
    comp, params, state = make(filter_cutoff=20.0, filter_order=2)
    traj = [inputs(Pa=np.sin(np.arange(5) + 0.1 * k) * 1e-3, Pd_dot=np.ones(5) * 1e-3,
                   q=0.2 + 1e-4 * np.cos(k + np.arange(6))) for k in range(40)]
    for k in range(20):
        state = comp.advance(k * h, h, state, traj[k], params)
    assert state["zi"].shape == (1, 2, 11) and np.any(state["zi"] != 0)
    restored = pickle.loads(pickle.dumps(copy_state(state)))
    other = CausalZnnController()
    for k in range(20, 40):
        oa = comp.outputs(k * h, state, traj[k], params)
        ob = other.outputs(k * h, restored, traj[k], params)
        np.testing.assert_array_equal(oa["eps"], ob["eps"])
        state = comp.advance(k * h, h, state, traj[k], params)
        restored = other.advance(k * h, h, restored, traj[k], params)
    np.testing.assert_array_equal(state["J"], restored["J"])
    with pytest.raises(ValueError, match="constant communication step"):
        comp.advance(40 * h, 2 * h, state, traj[0], params)


# --- closed loop -------------------------------------------------------------------------
def _rmse(controller, wiring, stop=2.0, plant=CabinRobot, plant_params=None, delayed=False):
    models = {"path": DesiredPath, "plant": plant, "noise": Disturbance, "controller": controller}
    params = {"path": {"shape": "circle", "size": 0.05, "duration": 20.0},
              "noise": {"kind": "none"}, "plant": plant_params or {}}
    units = {n: InProcessUnit(n, c) for n, c in models.items()}
    for n, u in units.items():
        u.setup(0.0, params.get(n, {}))
    conns = [replace(c, delayed=delayed) for c in connect(units, wiring)]
    m = Master(list(units.values()), conns, 0.0, stop, 1e-3)
    m.run()
    cols: dict[str, list[int]] = {}
    for i, (u, name) in enumerate(m.plan.signals):
        cols.setdefault(f"{u}.{units[u].variables[name].port}", []).append(i)
    res = {"time": m.times, **{k: m.results[:m.ticks_done, v] for k, v in cols.items()}}
    return summarize(res)["position_rmse_mm"]


def test_causal_loop_matches_the_paper_formulation_on_the_ideal_plant():
    paper = _rmse(ZnnController, PAPER_WIRING)
    causal = _rmse(CausalZnnController, CAUSAL_WIRING)
    assert causal == pytest.approx(paper, rel=1e-3)


def test_causal_loop_tracks_on_a_lagged_plant():
    ideal = _rmse(CausalZnnController, CAUSAL_WIRING)
    lagged = _rmse(CausalZnnController, CAUSAL_WIRING, plant=PneumaticCabinRobot,
                   plant_params={"tau": 0.02})
    assert lagged < 1.5 * ideal


def test_causal_loop_tracks_with_every_connection_delayed():
    """Every input one step late, as a Jacobi master delivers it: the pose change and the
    bellow change are still measured over the same interval."""
    ideal = _rmse(CausalZnnController, CAUSAL_WIRING)
    jacobi = _rmse(CausalZnnController, CAUSAL_WIRING, delayed=True)
    assert jacobi < 1.5 * ideal
