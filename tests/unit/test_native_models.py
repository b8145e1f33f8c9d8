"""The native (C) model files against their Python components, without the FMI plumbing.

Each model file is compiled with the test driver (``tests/native/model_driver.c``) and
stepped beside the in-process component on random parameters, inputs and step sizes
(hypothesis). Every output must agree within 1e-9 of the signal's range over the
trajectory: its span, at least 1e-4 of the port's largest magnitude (so at worst 1e-13
of that magnitude, some 500 ulps: a short random trajectory leaves some signals still at
roundoff around 0, e.g. Pa_dot's x of a straight arm, or eps = Pa_dot - J J^+ v with
Pa_dot = 0), and at least FLOOR (SI units) for a port that is only roundoff. The
parameter checks must give the Python messages word for word. Skipped when there is no C
compiler.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from components import (
    BroydenController,
    CabinRobot,
    CausalZnnController,
    ModelBasedController,
    PneumaticCabinRobot,
    ZnnController,
)
from components.contract import Kind
from components.controllers import J0_DEFAULT
from components.robot.plant import Q0_PAPER
from orchestrator.cosim.units import InProcessUnit
from tests.native_equivalence import quantity_scale, worst
from tests.native_model import NativeModel, NativeUnit, c_compiler, compile_model
from tests.paper_loop import CAUSAL_WIRING, paper_loop

pytestmark = pytest.mark.skipif(c_compiler() is None, reason="no C compiler")

NATIVE = (CabinRobot, ZnnController, PneumaticCabinRobot, CausalZnnController,
          BroydenController, ModelBasedController)
TOL = 1e-9
FLOOR = 1e-12
SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    out = tmp_path_factory.mktemp("native")
    return {cls: compile_model(cls, out) for cls in NATIVE}


def output_ports(cls):
    return [p.name for p in cls.ports_of(Kind.OUTPUT)]


def run_both(cls, lib, params, inputs_seq, steps, step_inputs=None):
    """Step the Python component and the C model through the same inputs and step sizes;
    returns per output port the (steps + 1, width) trajectories (python, native).
    ``step_inputs``: inputs set after each read of the outputs, for the step after it
    (default: none, the step takes the inputs read)."""
    py = cls()
    params = cls.make_params(params)
    assert py.check(params) == []
    native = NativeModel(cls, lib)
    try:
        native.set_all(params)
        assert native.check() == []
        native.init()
        state = py.initial_state(params)
        rows_py, rows_c = [], []
        for k, h in enumerate([*steps, None]):
            inputs = {**cls.default_inputs(), **inputs_seq[k]}
            native.set_all(inputs)
            rows_c.append(native.outputs())
            rows_py.append({n: np.atleast_1d(np.asarray(v, dtype=float))
                            for n, v in py.outputs(0.0, state, inputs, params).items()})
            if h is not None:
                if step_inputs is not None:
                    inputs = {**cls.default_inputs(), **step_inputs[k]}
                    native.set_all(inputs)
                assert native.advance(h) == 0
                state = py.advance(0.0, h, state, inputs, params)
        return {n: (np.array([r[n] for r in rows_py]), np.array([r[n] for r in rows_c]))
                for n in output_ports(cls)}
    finally:
        native.close()


def worst_relative_error(trajectories) -> tuple[float, str]:
    """max over flat signals of |C - Python| / range, and where."""
    worst, where = 0.0, ""
    for name, (a, b) in trajectories.items():
        assert a.shape == b.shape, name
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), name
        span = np.ptp(a, axis=0)
        scale = np.maximum(span, max(1e-4 * np.abs(a).max(), FLOOR))
        rel = np.nan_to_num(np.abs(a - b)) / scale
        if rel.max() > worst:
            worst, where = float(rel.max()), f"{name}[{int(rel.max(axis=0).argmax()) + 1}]"
    return worst, where


def vec(n, lo, hi):
    return st.lists(st.floats(lo, hi), min_size=n, max_size=n).map(np.array)


def moving(n, hi):
    """n rates of magnitude hi / 10 .. hi, either sign."""
    return st.tuples(vec(n, 0.1 * hi, hi), st.lists(st.booleans(), min_size=n, max_size=n)).map(
        lambda a: np.where(a[1], a[0], -a[0]))


steps_st = st.lists(st.floats(1e-4, 1e-2), min_size=6, max_size=6)


@st.composite
def plant_case(draw):
    params = {
        "d": draw(st.floats(0.03, 0.08)),
        "m0": draw(st.floats(0.5, 10)), "m1": draw(st.floats(0.1, 2)),
        "m2": draw(st.floats(0.1, 2)),
        "b0": draw(vec(3, -0.2, 0.2)),
        "q0": np.array(Q0_PAPER) + draw(vec(6, -0.03, 0.03)),
        "q_min": 0.12, "q_max": 0.28,
    }
    rate = draw(st.sampled_from([0.01, 0.1, 5.0]))  # 5 m/s saturates within a step
    inputs = [{"qdot": draw(vec(6, -rate, rate)), "attitude": draw(vec(3, -0.6, 0.6))}
              for _ in range(7)]
    return params, inputs, draw(steps_st)


# straight arm, vertical n (the Taylor and the vertical-n branches), an accelerating command
STRAIGHT = ({"q0": [0.2] * 6},
            [{"qdot": np.full(6, 0.01 * (1 + k)), "attitude": np.zeros(3)} for k in range(7)],
            [1e-3] * 6)


@SETTINGS
@example(case=STRAIGHT)
@given(case=plant_case())
def test_plant_matches_python(libs, case):
    params, inputs, steps = case
    worst, where = worst_relative_error(run_both(CabinRobot, libs[CabinRobot], params, inputs,
                                                 steps))
    assert worst < TOL, where


@SETTINGS
@given(case=plant_case())
def test_a_plant_step_after_new_inputs_uses_them_not_those_of_the_last_get(libs, case):
    # the C plant keeps the kinematics of its last get for the step after it: a step whose
    # inputs changed since (the next case's attitude and rates) must not reuse them
    params, inputs, steps = case
    trajectories = run_both(CabinRobot, libs[CabinRobot], params, inputs, steps,
                            step_inputs=inputs[1:])
    worst, where = worst_relative_error(trajectories)
    assert worst < TOL, where


@SETTINGS
@example(case=STRAIGHT, bellows=(0.0, 1.0), sensor=(0.0, 0))
@given(case=plant_case(),
       bellows=st.tuples(st.sampled_from([0.0, 1e-3, 0.02, 1e3]),
                         st.sampled_from([1.0, 0.05, 1e-3])),
       sensor=st.tuples(st.sampled_from([0.0, 1e-4, 0.01]), st.integers(0, 2**31 - 1)))
def test_pneumatic_plant_matches_python(libs, case, bellows, sensor):
    """tau (s) from the ideal 0 to far above the step, rate_max (m/s) from above every
    command to well below it, sensor noise off or on (the shared generator)."""
    params, inputs, steps = case
    cls = PneumaticCabinRobot
    params = {**params, "tau": bellows[0], "rate_max": bellows[1],
              "sigma_Pa": np.full(5, sensor[0]), "seed": sensor[1]}
    worst, where = worst_relative_error(run_both(cls, libs[cls], params, inputs, steps))
    assert worst < TOL, where


@st.composite
def controller_case(draw):
    J0 = np.array(J0_DEFAULT) * (1 + draw(vec(30, -0.2, 0.2)))
    smin = np.linalg.svd(J0.reshape(5, 6), compute_uv=False)[-1]
    params = {
        "J0": J0, "gamma": draw(st.floats(0.5, 20)),
        "activation": draw(st.sampled_from(["laf", "psaf"])),
        "p": draw(st.sampled_from([3, 5, 7])), "xi": draw(st.floats(2, 6)),
        "update_jacobian": draw(st.booleans()),
        "qdot_eps": draw(st.sampled_from([1e-6, 1e-3])),
        # below and above s_min: the exact and the damped inverse
        "sigma_min": smin * draw(st.sampled_from([0.5, 1.5, 3.0])),
        "damping": draw(st.sampled_from([0.0, 1e-3, 0.5])),
    }
    err = draw(st.sampled_from([1e-3, 2.0]))  # 2: |e| >= 1 reaches PSAF's power branch
    inputs = []
    for _ in range(7):
        pa = draw(vec(5, -0.5, 0.5))
        inputs.append({"Pa": pa, "Pd": pa + draw(vec(5, -err, err)),
                       **{n: draw(vec(5, -0.01, 0.01))
                          for n in ("Pd_dot", "Pa_dot", "Pa_ddot", "zeta")}})
    return params, inputs, draw(steps_st)


@SETTINGS
@given(case=controller_case())
def test_controller_matches_python(libs, case):
    params, inputs, steps = case
    trajectories = run_both(ZnnController, libs[ZnnController], params, inputs, steps)
    # the Eq. 26 update can shrink a singular value of J by 1 + h / h_prev per step (a jump
    # of the command from rest); J^+ then carries cond(J) eps of roundoff in any
    # implementation: compare where J stays well conditioned
    assume(max(np.linalg.cond(J.reshape(5, 6)) for J in trajectories["J"][0]) < 1e4)
    worst, where = worst_relative_error(trajectories)
    assert worst < TOL, where


@st.composite
def causal_case(draw):
    params, inputs, steps = draw(controller_case())  # filter off: see test_causal_filter
    # smooth sampled Pa and q (quadratic in t, moving: a still arm gives rates that are
    # only roundoff) with a little sensor noise
    t = np.concatenate([[0.0], np.cumsum(steps)])
    pa0, pa1, pa2 = draw(vec(5, -0.5, 0.5)), draw(moving(5, 0.05)), draw(vec(5, -0.5, 0.5))
    q0 = np.array(Q0_PAPER) + draw(vec(6, -0.02, 0.02))
    q1, q2 = draw(moving(6, 0.01)), draw(vec(6, -0.1, 0.1))
    noise = draw(st.sampled_from([0.0, 1e-7]))
    for k, inp in enumerate(inputs):
        inp.pop("Pa_dot")
        inp.pop("Pa_ddot")
        pa = pa0 + pa1 * t[k] + pa2 * t[k] ** 2 + noise * draw(vec(5, -1, 1))
        inp["Pd"] = inp["Pd"] - inp["Pa"] + pa
        inp["Pa"] = pa
        inp["q"] = q0 + q1 * t[k] + q2 * t[k] ** 2 + noise * draw(vec(6, -1, 1))
    return params, inputs, steps


@SETTINGS
@given(case=causal_case())
def test_causal_controller_matches_python(libs, case):
    params, inputs, steps = case
    cls = CausalZnnController
    trajectories = run_both(cls, libs[cls], params, inputs, steps)
    assume(max(np.linalg.cond(J.reshape(5, 6)) for J in trajectories["J"][0]) < 1e4)
    worst, where = worst_relative_error(trajectories)
    assert worst < TOL, where



def sampled_pose_and_bellows(draw, inputs, steps):
    """Replace the drawn Pa and q by smooth moving ones (quadratic in t), Pd kept at its
    offset from Pa: a secant update needs bellows that move."""
    t = np.concatenate([[0.0], np.cumsum(steps)])
    pa0, pa1, pa2 = draw(vec(5, -0.5, 0.5)), draw(moving(5, 0.05)), draw(vec(5, -0.5, 0.5))
    q0 = np.array(Q0_PAPER) + draw(vec(6, -0.02, 0.02))
    q1, q2 = draw(moving(6, 0.01)), draw(vec(6, -0.1, 0.1))
    for k, inp in enumerate(inputs):
        pa = pa0 + pa1 * t[k] + pa2 * t[k] ** 2
        inp["Pd"] = inp["Pd"] - inp["Pa"] + pa
        inp["Pa"] = pa
        inp["q"] = q0 + q1 * t[k] + q2 * t[k] ** 2


@st.composite
def broyden_case(draw):
    params, inputs, steps = draw(controller_case())
    params = {k: params[k] for k in ("J0", "gamma", "sigma_min", "damping")}
    params.update({"update_gain": draw(st.sampled_from([0.0, 0.3, 1.0])),
                   "dq_eps": draw(st.sampled_from([0.0, 1e-7, 1e-4])),
                   "dq_min": draw(st.sampled_from([0.0, 1e-5, 1e-2])),
                   "dq_source": draw(st.sampled_from(["command", "measured"]))})
    sampled_pose_and_bellows(draw, inputs, steps)
    return params, inputs, steps


@SETTINGS
@given(case=broyden_case())
def test_broyden_controller_matches_python(libs, case):
    params, inputs, steps = case
    cls = BroydenController
    trajectories = run_both(cls, libs[cls], params, inputs, steps)
    assume(max(np.linalg.cond(J.reshape(5, 6)) for J in trajectories["J"][0]) < 1e4)
    worst, where = worst_relative_error(trajectories)
    assert worst < TOL, where


@st.composite
def model_based_case(draw):
    params, inputs, steps = draw(controller_case())
    params = {k: params[k] for k in ("gamma", "damping")}
    params.update({"d": draw(st.floats(0.03, 0.08)), "m0": draw(st.floats(0.5, 10)),
                   "m1": draw(st.floats(0.1, 2)), "m2": draw(st.floats(0.1, 2)),
                   "b0": draw(vec(3, -0.2, 0.2)), "attitude": draw(vec(3, -0.6, 0.6)),
                   "sigma_min": draw(st.sampled_from([1e-3, 0.05, 1.0]))})
    sampled_pose_and_bellows(draw, inputs, steps)
    return params, inputs, steps


# a straight arm: vertical n, the Taylor branch and the vertical-n rows of J
STRAIGHT_CONTROL = ({}, [{"q": np.full(6, 0.2), "Pd": np.full(5, 0.01 * k)} for k in range(7)],
                    [1e-3] * 6)


@SETTINGS
@example(case=STRAIGHT_CONTROL)
@given(case=model_based_case())
def test_model_based_controller_matches_python(libs, case):
    params, inputs, steps = case
    cls = ModelBasedController
    worst, where = worst_relative_error(run_both(cls, libs[cls], params, inputs, steps))
    assert worst < TOL, where

@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(order=st.integers(1, 8), cutoff_h=st.floats(0.02, 0.45), h=st.sampled_from([1e-3, 1e-2]),
       noise=st.sampled_from([0.0, 1e-5]))
def test_causal_filter_matches_scipy(libs, order, cutoff_h, h, noise):
    """The low-passed samples y (the state's y1) follow scipy's butter/sosfilt within 1e-12
    of their magnitude, for cutoffs of 2 % to 45 % of the sample rate. (Narrower filters
    have poles so close to 1 that the section coefficients' rounding shows in both: at 2 Hz
    and 1 ms, order 8, the two differ by 1e-7 of the range.)"""
    cls = CausalZnnController
    params = cls.make_params({"filter_cutoff": cutoff_h / h, "filter_order": order,
                              "update_jacobian": False})
    py, native = cls(), NativeModel(cls, libs[cls])
    native.set_all(params)
    native.init()
    state = py.initial_state(params)
    rng = np.random.default_rng(order)
    ys, yc = [], []
    for k in range(200):
        t = k * h
        inputs = {**cls.default_inputs(),
                  "Pa": 0.3 + 0.01 * np.sin(7 * t + np.arange(5)) + noise * rng.standard_normal(5),
                  "q": 0.2 + 0.01 * np.cos(3 * t + np.arange(6))}
        native.set_all(inputs)
        state = py.advance(t, h, state, inputs, params)
        assert native.advance(h) == 0
        ys.append(state["y1"].copy())
        yc.append(native.x[61:72].copy())  # y1 in the native state
    native.close()
    ys, yc = np.array(ys), np.array(yc)
    # the recursion's roundoff scales with the signal, not with its (here small) swing
    assert np.abs(ys - yc).max() < 1e-12 * np.abs(ys).max()


def test_causal_filter_step_errors(libs):
    """A cutoff above Nyquist and a changed step are refused with Python's message."""
    cls = CausalZnnController
    for cutoff, steps in ((600.0, (1e-3,)), (10.0, (1e-3, 2e-3))):
        params = cls.make_params({"filter_cutoff": cutoff})
        py, state = cls(), None
        native = NativeModel(cls, libs[cls])
        native.set_all(params)
        native.init()
        state = py.initial_state(params)
        inputs = cls.default_inputs()
        for h in steps:
            try:
                state = py.advance(0.0, h, state, inputs, params)
                expected = None
            except ValueError as exc:
                expected = str(exc)
            assert (native.advance(h) != 0) == (expected is not None)
        assert native.lib.drv_errors(native.handle).decode().strip() == expected
        native.close()


def test_pinv_is_numpy_damped_pinv(libs):
    """The state's J^+ (one-sided Jacobi in C) equals numpy's SVD route, both branches."""
    from components.controllers import damped_pinv
    rng = np.random.default_rng(7)
    J = np.array(J0_DEFAULT).reshape(5, 6)
    for sigma_min in (1e-3, 1.0, 3.0):
        for J_case in (J, J * (1 + 0.3 * rng.standard_normal(J.shape))):
            m = NativeModel(ZnnController, libs[ZnnController])
            m.set_all({"J0": J_case.reshape(-1), "sigma_min": sigma_min, "damping": 0.2})
            m.init()
            want = damped_pinv(J_case, sigma_min, 0.2)
            got = m.x[37:67].reshape(6, 5).copy()  # the pinv slot of the state
            m.close()
            assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def messages_match(cls, lib, overrides):
    py = cls()
    native = NativeModel(cls, lib)
    try:
        params = cls.make_params(overrides)
        native.set_all(params)
        assert native.check() == py.check(params)
        return len(py.check(params))
    finally:
        native.close()


bad = st.sampled_from([-1.0, 0.0, math.nan, 1e-7, 123456789012345678.0])


@SETTINGS
@given(d=bad | st.just(0.05), m0=bad | st.just(5.0), q_min=bad | st.just(0.12),
       q_max=st.sampled_from([0.1, 0.28, math.nan]), q0_bad=st.booleans())
def test_plant_check_messages(libs, d, m0, q_min, q_max, q0_bad):
    q0 = np.array(Q0_PAPER) * (2.0 if q0_bad else 1.0)
    messages_match(CabinRobot, libs[CabinRobot],
                   {"d": d, "m0": m0, "m2": d, "q_min": q_min, "q_max": q_max, "q0": q0})


@SETTINGS
@given(activation=st.sampled_from(["laf", "psaf", "tanh", "it's", ""]),
       gamma=bad | st.just(5.0), p=st.sampled_from([-3, 1, 3, 4, 5]),
       xi=st.sampled_from([1.0, 2.0, math.nan]), small=bad, J0_zero=st.booleans())
def test_controller_check_messages(libs, activation, gamma, p, xi, small, J0_zero):
    messages_match(ZnnController, libs[ZnnController],
                   {"activation": activation, "gamma": gamma, "p": p, "xi": xi,
                    "qdot_eps": small, "sigma_min": small, "damping": small,
                    "J0": np.zeros(30) if J0_zero else J0_DEFAULT})


@SETTINGS
@given(cutoff=st.sampled_from([-1.0, 0.0, 5.0, math.inf, math.nan]),
       order=st.integers(-1, 10), gamma=bad | st.just(5.0))
def test_causal_check_messages(libs, cutoff, order, gamma):
    messages_match(CausalZnnController, libs[CausalZnnController],
                   {"filter_cutoff": cutoff, "filter_order": order, "gamma": gamma})



@SETTINGS
@given(source=st.sampled_from(["command", "measured", "it's", ""]), gamma=bad | st.just(5.0),
       gain=st.sampled_from([-0.1, 0.0, 0.5, 1.5, math.nan]), small=bad, J0_zero=st.booleans())
def test_broyden_check_messages(libs, source, gamma, gain, small, J0_zero):
    messages_match(BroydenController, libs[BroydenController],
                   {"dq_source": source, "gamma": gamma, "update_gain": gain,
                    "dq_eps": small, "dq_min": -small, "sigma_min": small, "damping": small,
                    "J0": np.zeros(30) if J0_zero else J0_DEFAULT})


@SETTINGS
@given(gamma=bad | st.just(5.0), small=bad, d=bad | st.just(0.05), m0=bad | st.just(5.0),
       b0=st.sampled_from([(0.0, 0.0, 0.1), (0.0, math.nan, 0.1), (math.inf, 0.0, 0.0)]),
       attitude=st.sampled_from([(0.0, 0.0, 0.0), (0.1, -4.0, 0.0), (math.nan, 0.0, 3.0)]))
def test_model_based_check_messages(libs, gamma, small, d, m0, b0, attitude):
    messages_match(ModelBasedController, libs[ModelBasedController],
                   {"gamma": gamma, "sigma_min": small, "damping": small, "d": d, "m0": m0,
                    "m1": small, "m2": d, "b0": b0, "attitude": attitude})

def test_check_messages_can_fail(libs):
    """The message comparison sees a problem: every parameter wrong at once."""
    assert messages_match(ZnnController, libs[ZnnController],
                          {"activation": "x", "gamma": -1, "p": 2, "xi": 0, "qdot_eps": 0,
                           "sigma_min": 0, "damping": -1, "J0": np.zeros(30)}) == 8


def closed_loop(native_libs, activation, stop, causal=False):
    def make(name, cls):
        lib = native_libs.get(cls)
        return NativeUnit(name, cls, lib) if lib else InProcessUnit(name, cls)
    extra = {"models": {"controller": CausalZnnController}, "wiring": CAUSAL_WIRING} \
        if causal else {}
    master = paper_loop(stop, params={"controller": {"activation": activation}}, make=make,
                        **extra)
    master.run()
    return master


def worst_quantity_error(ref, ours) -> tuple[float, tuple[str, str]]:
    """max over recorded signals of |C - Python| / the range of its physical quantity over
    the run (tests.native_equivalence.quantity_scale says why not its own range)."""
    assert ours.plan.signals == ref.plan.signals
    a, b = ref.results[:ref.ticks_done], ours.results[:ours.ticks_done]
    units = {u.name: u for u in ref.units}
    physical = [units[u].variables[n].physical_unit for u, n in ref.plan.signals]
    err, col = worst(a, b, quantity_scale(a, physical))
    return err, ref.plan.signals[col]


@pytest.mark.parametrize("activation", ["psaf", "laf"])
def test_paper_circle_closed_loop(libs, activation):
    """The first 4 s of the paper circle with plant and controller in C (path and noise in
    Python): every recorded signal within 1e-9 of its quantity's range over the run."""
    worst, where = worst_quantity_error(closed_loop({}, activation, 4.0),
                                    closed_loop(libs, activation, 4.0))
    assert worst < TOL, where


CAUSAL_TOL = 1e-7


def test_causal_paper_circle_closed_loop(libs):
    """The same for the causal controller (it reads only the sampled Pa and q), within
    CAUSAL_TOL: its update takes the second difference of the sampled q, so the first
    1-ulp difference of q (3e-17 m, from a 1e-16 relative difference of qdot) enters as
    3e-11 m/s^2 at h = 1 ms; measured 1.5e-8 of Pa_ddot's range over these 4 s (1e-9 is
    below what the formulation resolves in any two implementations)."""
    worst, where = worst_quantity_error(closed_loop({}, "psaf", 4.0, causal=True),
                                        closed_loop(libs, "psaf", 4.0, causal=True))
    assert worst < CAUSAL_TOL, where
