"""Swap-in components behind the fixed ports: pneumatic plant, Broyden and model-based controllers.

Analytic facts (bitwise equality with CabinRobot at tau = 0, the exact first-order step
response, rate and length limits, seeded sensor noise, Broyden's secant condition, the
model Jacobian) and short closed-loop runs on the paper's circle.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from components import REGISTRY, CabinRobot
from components.broyden_controller import BroydenController
from components.contract import Kind, copy_state
from components.controllers import damped_pinv
from components.kalman_znn_controller import KalmanZnnController
from components.model_based_controller import ModelBasedController
from components.pneumatic_robot import PneumaticCabinRobot
from components.port_table import render
from components.robot.kinematics import ArmGeometry, forward
from components.znn_controller import ZnnController
from tests.paper_loop import paper_loop

Q0 = np.array([0.200, 0.210, 0.190, 0.200, 0.210, 0.190])
NEW = (PneumaticCabinRobot, BroydenController, ModelBasedController, KalmanZnnController)


def _signature(ports):
    return [(p.name, p.kind, p.size, p.units(), p.type) for p in ports
            if p.kind is not Kind.PARAMETER]


# --- declarations ------------------------------------------------------------------------
@pytest.mark.parametrize("cls", NEW)
def test_registered_named_and_united(cls):
    assert REGISTRY[cls.fmu_name] is cls
    assert cls.fmu_name == cls.__name__ and cls.fmu_description
    for p in cls.ports:
        assert all(u for u in p.units()), p.name
        assert p.description, p.name
    assert cls().check(cls.default_params()) == []


@pytest.mark.parametrize("cls", NEW)
def test_readme_port_table_is_current(cls):
    folder = Path(__file__).resolve().parents[2] / "components" / cls.__module__.split(".")[1]
    text = (folder / "README.md").read_text()
    assert render(text, cls) == text, "stale: regenerate with components.port_table.render"
    assert re.search(r"Eqs?\. \d", text)


def test_pneumatic_ports_extend_cabin_robot():
    n = len(CabinRobot.ports)
    assert PneumaticCabinRobot.ports[:n] == CabinRobot.ports
    extra = PneumaticCabinRobot.ports[n:]
    assert [p.name for p in extra if p.kind is not Kind.PARAMETER] == ["Pa_true"]


@pytest.mark.parametrize("cls", (BroydenController, ModelBasedController))
def test_controllers_share_the_znn_port_set(cls):
    assert _signature(cls.ports) == _signature(ZnnController.ports)
    assert cls.port("J0").start == ZnnController.port("J0").start


def test_model_based_declares_q_feedthrough_only_where_used():
    for name in ("qdot", "eps", "J"):
        assert "q" in ModelBasedController.port(name).depends_on
    assert "q" not in ModelBasedController.port("e").depends_on
    for name in ("qdot", "eps", "J"):  # the model-free ones never read q
        assert "q" not in BroydenController.port(name).depends_on


@pytest.mark.parametrize("cls, name, value, allowed", [
    (PneumaticCabinRobot, "tau", -0.01, "tau"),
    (PneumaticCabinRobot, "rate_max", 0.0, "rate_max"),
    (PneumaticCabinRobot, "sigma_Pa", [0, 0, -1e-3, 0, 0], "sigma_Pa"),
    (PneumaticCabinRobot, "seed", -1, "seed"),
    (PneumaticCabinRobot, "q_min", 0.0, "q_min"),
    (BroydenController, "update_gain", 1.5, "update_gain"),
    (BroydenController, "dq_eps", -1e-9, "dq_eps"),
    (BroydenController, "dq_min", -1e-9, "dq_min"),
    (BroydenController, "gamma", 0.0, "gamma"),
    (BroydenController, "J0", [0.0] * 30, "J0"),
    (ModelBasedController, "d", 0.0, "d"),
    (ModelBasedController, "m1", -0.5, "m1"),
    (ModelBasedController, "gamma", -1.0, "gamma"),
    (ModelBasedController, "attitude", [4.0, 0, 0], "attitude"),
])
def test_check_names_parameter_and_range(cls, name, value, allowed):
    errs = cls().check(cls.make_params({name: value}))
    assert len(errs) == 1 and errs[0].startswith(f"{allowed} = ") and "allowed" in errs[0]


# --- pneumatic plant ---------------------------------------------------------------------
def _step(comp, params, state, t, h, inputs):
    outs = comp.outputs(t, state, inputs, params)
    return outs, comp.advance(t, h, state, inputs, params)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_pneumatic_tau0_equals_cabin_robot_bitwise(seed):
    rng = np.random.default_rng(seed)
    ideal, pneu = CabinRobot(), PneumaticCabinRobot()
    pi, pp = ideal.make_params(), pneu.make_params()
    si, sp = ideal.initial_state(pi), pneu.initial_state(pp)
    t = 0.0
    for k in range(60):   # random rates (some drive bellows into the stops), steps, attitude
        h = float(rng.uniform(5e-4, 5e-3))
        ins = {"qdot": rng.normal(0, 0.02, 6), "attitude": rng.normal(0, 0.1, 3)}
        oi, si = _step(ideal, pi, si, t, h, ins)
        op, sp = _step(pneu, pp, sp, t, h, ins)
        for name in oi:
            assert np.array_equal(oi[name], op[name]), (k, name)
        t += h
    assert np.array_equal(si["q"], sp["q"])


def test_first_order_step_response_is_exact():
    tau, u = 0.05, 0.004
    for h in (1e-3, 1e-2):  # the exact discretisation does not depend on the step
        comp = PneumaticCabinRobot()
        params = comp.make_params({"tau": tau})
        state = comp.initial_state(params)
        ins = {"qdot": np.full(6, u), "attitude": np.zeros(3)}
        pa_dot_prev = None
        for k in range(int(round(0.2 / h)) + 1):
            t = k * h
            v_exact = u * (-np.expm1(-t / tau))
            q_exact = Q0 + u * (t - tau * (-np.expm1(-t / tau)))
            np.testing.assert_allclose(state["v"], v_exact, rtol=0, atol=1e-15)
            np.testing.assert_allclose(state["q"], q_exact, rtol=0, atol=1e-15)
            outs = comp.outputs(t, state, ins, params)
            J = forward(state["q"], np.zeros(3), ArmGeometry(), jacobian=True).J
            np.testing.assert_allclose(outs["Pa_dot"], J @ state["v"], rtol=0, atol=1e-15)
            if pa_dot_prev is not None:  # backward difference of the actual pose rate
                np.testing.assert_allclose(outs["Pa_ddot"], (outs["Pa_dot"] - pa_dot_prev) / h,
                                           rtol=1e-9, atol=1e-12)
            pa_dot_prev = outs["Pa_dot"]
            state = comp.advance(t, h, state, ins, params)
        # after the last advance, t = 0.2 s + h: the rate has covered 1 - exp(-t/tau)
        assert state["v"][0] / u == pytest.approx(1 - np.exp(-(t + h) / tau), abs=1e-12)


def test_pa_dot_has_no_numeric_feedthrough_when_lagged():
    comp = PneumaticCabinRobot()
    params = comp.make_params({"tau": 0.02})
    state = comp.initial_state(params)
    state["v"] = np.full(6, 1e-3)
    a = comp.outputs(0.0, state, {"qdot": np.zeros(6), "attitude": np.zeros(3)}, params)
    b = comp.outputs(0.0, state, {"qdot": np.full(6, 0.05), "attitude": np.zeros(3)}, params)
    assert np.array_equal(a["Pa_dot"], b["Pa_dot"])
    ideal = comp.make_params({"tau": 0.0})
    c = comp.outputs(0.0, state, {"qdot": np.full(6, 0.05), "attitude": np.zeros(3)}, ideal)
    assert not np.array_equal(a["Pa_dot"], c["Pa_dot"])


@settings(max_examples=25, deadline=None)
@given(cmds=arrays(np.float64, (40, 6), elements=st.floats(-0.5, 0.5)),
       tau=st.sampled_from([0.0, 0.003, 0.05]), rate_max=st.floats(1e-3, 0.05))
def test_rate_and_length_limits_hold(cmds, tau, rate_max):
    comp = PneumaticCabinRobot()
    params = comp.make_params({"tau": tau, "rate_max": rate_max, "q_min": 0.195,
                               "q_max": 0.205, "q0": (0.2,) * 6})
    state = comp.initial_state(params)
    h = 1e-3
    for k, cmd in enumerate(cmds):
        ins = {"qdot": cmd, "attitude": np.zeros(3)}
        outs, new = _step(comp, params, state, k * h, h, ins)
        rate = comp.actual_rate(state, ins, params)
        assert np.all(np.abs(rate) <= rate_max)
        assert np.all(np.abs(new["v"]) <= rate_max)
        assert np.all(np.abs(new["q"] - state["q"]) <= rate_max * h + 1e-15)  # + rounding of q
        assert np.all((new["q"] >= 0.195) & (new["q"] <= 0.205))
        state = new


def test_length_stop_sets_flag_and_stops_lagged_bellow():
    comp = PneumaticCabinRobot()
    params = comp.make_params({"tau": 0.01, "q_max": 0.2101})
    state = comp.initial_state(params)
    ins = {"qdot": np.array([0.0, 0.01, 0.0, 0.0, 0.0, 0.0]), "attitude": np.zeros(3)}
    for k in range(100):
        state = comp.advance(k * 1e-3, 1e-3, state, ins, params)
    assert state["q"][1] == 0.2101 and state["saturated"] == 1.0 and state["v"][1] == 0.0


def _noisy_run(params, n, restore_at=None):
    comp = PneumaticCabinRobot()
    state = comp.initial_state(params)
    ins = {"qdot": np.zeros(6), "attitude": np.zeros(3)}
    pas, saved = [], None
    for k in range(n):
        if k == restore_at:
            saved = copy_state(state)
        pas.append(comp.outputs(k * 1e-3, state, ins, params)["Pa"])
        state = comp.advance(k * 1e-3, 1e-3, state, ins, params)
    return np.array(pas), saved, comp


def test_sensor_noise_is_seeded_deterministic_and_has_the_set_std():
    sigma = np.array([1e-4, 2e-4, 3e-4, 1e-3, 2e-3])
    params = PneumaticCabinRobot.make_params({"sigma_Pa": sigma, "seed": 7})
    a, saved, comp = _noisy_run(params, 4000, restore_at=1234)
    b, _, _ = _noisy_run(params, 4000)
    c, _, _ = _noisy_run(PneumaticCabinRobot.make_params({"sigma_Pa": sigma, "seed": 8}), 4000)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    # restoring a saved state replays the same samples
    ins = {"qdot": np.zeros(6), "attitude": np.zeros(3)}
    assert np.array_equal(comp.outputs(1.234, saved, ins, params)["Pa"], a[1234])
    true = forward(Q0, np.zeros(3), ArmGeometry()).Pa
    err = a - true
    n = len(err)  # std estimate of n samples: relative error ~ 1/sqrt(2n) = 1.1 %
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.05)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / np.sqrt(n))
    # only Pa is noisy
    o = comp.outputs(0.0, saved, ins, params)
    o0 = CabinRobot().outputs(0.0, CabinRobot().initial_state(CabinRobot.make_params()), ins,
                              CabinRobot.make_params())
    assert np.array_equal(o["Pa_dot"], o0["Pa_dot"]) and np.array_equal(o["r0"], o0["r0"])


@settings(max_examples=20, deadline=None)
@given(qdot=arrays(np.float64, 6, elements=st.floats(-0.05, 0.05)),
       attitude=arrays(np.float64, 3, elements=st.floats(-0.5, 0.5)),
       sigma=st.sampled_from([0.0, 1e-4, 1e-2]), seed=st.integers(0, 2**31 - 1))
def test_true_pose_is_fk_of_q_and_the_noise_is_all_in_pa(qdot, attitude, sigma, seed):
    """Pa_true = FK(q) at every step, whatever the noise; Pa - Pa_true = sigma n_k."""
    comp = PneumaticCabinRobot()
    params = comp.make_params({"sigma_Pa": np.full(5, sigma), "seed": seed, "tau": 0.01})
    state = comp.initial_state(params)
    ins = {"qdot": qdot, "attitude": attitude}
    for k in range(5):
        o = comp.outputs(k * 1e-3, state, ins, params)
        fk = forward(o["q"], attitude, ArmGeometry()).Pa
        np.testing.assert_allclose(o["Pa_true"], fk, rtol=0, atol=1e-15)
        np.testing.assert_allclose(o["Pa"] - o["Pa_true"], sigma * state["noise"], rtol=0,
                                   atol=1e-15)
        state = comp.advance(k * 1e-3, 1e-3, state, ins, params)


# --- Broyden -----------------------------------------------------------------------------
@settings(max_examples=50, deadline=None)
@given(J=arrays(np.float64, (5, 6), elements=st.floats(-30, 30)),
       dq=arrays(np.float64, 6, elements=st.floats(-1e-3, 1e-3)),
       dPa=arrays(np.float64, 5, elements=st.floats(-1e-2, 1e-2)),
       x=arrays(np.float64, 6, elements=st.floats(-1, 1)))
def test_broyden_update_meets_the_secant_condition(J, dq, dPa, x):
    if np.linalg.norm(dq) < 1e-7:
        dq = dq + 1e-6
    Jn = BroydenController.broyden(J, dq, dPa, 1.0, 0.0)
    scale = np.abs(dPa).max() + np.abs(J).max() * np.abs(dq).max() * 6
    np.testing.assert_allclose(Jn @ dq, dPa, rtol=0, atol=1e-12 * scale + 1e-18)
    x_perp = x - dq * (dq @ x) / (dq @ dq)  # directions orthogonal to dq are left alone
    np.testing.assert_allclose(Jn @ x_perp, J @ x_perp, rtol=0, atol=1e-9 * (1 + np.abs(J).max()))


@pytest.mark.parametrize("source", ["command", "measured"])
def test_broyden_component_uses_last_step_pose_and_bellow_change(source):
    comp = BroydenController()
    params = comp.make_params({"dq_eps": 0.0, "dq_source": source})
    state = comp.initial_state(params)
    rng = np.random.default_rng(3)
    h = 1e-3
    ins0 = {"Pd": rng.normal(0, 0.01, 5), "Pd_dot": rng.normal(0, 0.01, 5),
            "Pa": rng.normal(0, 0.01, 5), "Pa_dot": np.zeros(5), "Pa_ddot": np.zeros(5),
            "zeta": np.zeros(5), "q": Q0.copy()}
    qdot0 = comp.outputs(0.0, state, ins0, params)["qdot"]
    state = comp.advance(0.0, h, state, ins0, params)
    assert np.array_equal(state["J"], np.reshape(params["J0"], (5, 6)))  # no history yet
    dPa = rng.normal(0, 1e-5, 5)
    q1 = Q0 + h * qdot0 + (rng.normal(0, 1e-7, 6) if source == "measured" else 0.0)
    ins1 = dict(ins0, Pa=ins0["Pa"] + dPa, q=q1)
    qdot1 = comp.outputs(h, state, ins1, params)["qdot"]
    state = comp.advance(h, h, state, ins1, params)
    np.testing.assert_array_equal(state["dq_cmd"], h * qdot1)  # the command actually sent
    dq = h * qdot0 if source == "command" else q1 - Q0
    np.testing.assert_allclose(state["J"] @ dq, dPa, rtol=1e-9, atol=1e-15)
    assert comp.outputs(2 * h, state, ins1, params)["J"].tolist() == state["J"].ravel().tolist()


# --- model-based -------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(q=arrays(np.float64, 6, elements=st.floats(0.16, 0.24)),
       v=arrays(np.float64, 5, elements=st.floats(-0.01, 0.01)),
       d=st.floats(0.03, 0.08))
def test_model_based_jacobian_is_the_kinematics_jacobian(q, v, d):
    comp = ModelBasedController()
    params = comp.make_params({"d": d, "b0": (0.0, 0.01, 0.12)})
    J = forward(q, np.zeros(3), ArmGeometry(d=d, b0=(0.0, 0.01, 0.12)), jacobian=True).J
    ins = {"Pd": np.zeros(5), "Pd_dot": v, "Pa": np.zeros(5), "Pa_dot": np.zeros(5),
           "Pa_ddot": np.zeros(5), "zeta": np.zeros(5), "q": q}
    outs = comp.outputs(0.0, {}, ins, params)
    assert np.array_equal(outs["J"], J.ravel())
    np.testing.assert_array_equal(outs["qdot"], damped_pinv(J, 1e-3, 1e-3) @ v)
    if np.linalg.svd(J, compute_uv=False)[-1] > 0.1:  # full row rank (not a straight arm)
        np.testing.assert_allclose(J @ outs["qdot"], v, rtol=0, atol=1e-12)


# --- closed loop on the circle -----------------------------------------------------------
def closed_loop(plant, ctrl, stop, plant_params=None, ctrl_params=None):
    m = paper_loop(stop, models={"plant": plant, "controller": ctrl},
                   params={"plant": plant_params or {}, "controller": ctrl_params or {}})
    m.run()
    e = m.signal("controller", [f"e[{i}]" for i in range(1, 6)])
    q = m.signal("plant", [f"q[{i}]" for i in range(1, 7)])
    sat = m.signal("plant", ["saturated"])
    return np.linalg.norm(e[:, :3], axis=1), np.linalg.norm(e[:, 3:], axis=1), q, sat


def _noise(sigma):
    return {f"sigma_Pa[{i}]": sigma for i in range(1, 6)}


@pytest.mark.parametrize("plant, ctrl, stop, plant_params, ctrl_params, last_max_mm", [
    (CabinRobot, BroydenController, 3.0, {}, {}, 0.01),
    (CabinRobot, ModelBasedController, 3.0, {}, {}, 0.01),
    (PneumaticCabinRobot, ModelBasedController, 2.0, {"tau": 0.02}, {}, 0.05),
    (PneumaticCabinRobot, BroydenController, 2.0, {"tau": 0.02}, {"dq_source": "measured"},
     0.05),
    (PneumaticCabinRobot, BroydenController, 2.0, _noise(1e-5), {"dq_min": 1e-4}, 0.1),
], ids=["broyden", "model", "model-lag", "broyden-lag-measured", "broyden-noise"])
def test_closed_loop_circle_tracks(plant, ctrl, stop, plant_params, ctrl_params, last_max_mm):
    ep, eo, q, sat = closed_loop(plant, ctrl, stop, plant_params, ctrl_params)
    assert ep[0] > 1e-3                                   # starts 1.5 mm off the path
    assert ep[-500:].max() * 1e3 < last_max_mm < 0.1 * ep[0] * 1e3
    assert eo[-500:].max() < 1e-3
    assert np.all(np.isfinite(ep))
    assert q.min() > 0.16 and q.max() < 0.24 and not sat.any()   # the paper's band
