"""Tier 1: the ZNN controller (Eqs. 21-28) against linear algebra and analytic facts."""

from __future__ import annotations

import numpy as np
import pytest

from components.controllers import damped_pinv
from components.znn_controller.component import ZnnController

RNG = np.random.default_rng(12345)


def psaf_ref(x, p=3, xi=3.0):
    """Eq. 23 as printed, elementwise."""
    x = np.asarray(x, dtype=float)
    sig = ((1 + np.exp(-xi)) / (1 - np.exp(-xi))) * (1 - np.exp(-xi * x)) / (1 + np.exp(-xi * x))
    return np.where(np.abs(x) >= 1, x**p, sig)


def well_conditioned_j():
    U, _ = np.linalg.qr(RNG.standard_normal((5, 5)))
    V, _ = np.linalg.qr(RNG.standard_normal((6, 6)))
    S = np.zeros((5, 6))
    S[np.arange(5), np.arange(5)] = [3.0, 2.0, 1.5, 1.0, 0.5]
    return U @ S @ V.T


def make(**over):
    comp = ZnnController()
    params = ZnnController.make_params(over)
    assert comp.check(params) == []
    return comp, params, comp.initial_state(params)


def inputs(**over):
    d = {k: np.zeros(n) for k, n in (("Pd", 5), ("Pd_dot", 5), ("Pa", 5), ("Pa_dot", 5),
                                      ("Pa_ddot", 5), ("zeta", 5), ("q", 6))}
    d.update({k: np.asarray(v, dtype=float) for k, v in over.items()})
    return d


@pytest.mark.parametrize("act", ["laf", "psaf"])
@pytest.mark.parametrize("gamma", [1.0, 5.0, 10.0])
def test_law_equals_pinv(act, gamma):
    """Eq. 28: qdot = J^+ (Pd_dot + gamma F(Pd - Pa) + zeta)."""
    J = well_conditioned_j()
    comp, params, state = make(activation=act, gamma=gamma, J0=J.reshape(-1))
    # errors on both sides of |e| = 1 so both PSAF branches are used
    ins = inputs(Pd=RNG.uniform(-2, 2, 5), Pa=RNG.uniform(-0.5, 0.5, 5),
                 Pd_dot=RNG.standard_normal(5), zeta=RNG.standard_normal(5) * 0.01)
    e = ins["Pd"] - ins["Pa"]
    assert np.any(np.abs(e) > 1) and np.any(np.abs(e) < 1)
    F = e if act == "laf" else psaf_ref(e)
    want = np.linalg.pinv(J) @ (ins["Pd_dot"] + gamma * F + ins["zeta"])
    out = comp.outputs(0.0, state, ins, params)
    np.testing.assert_allclose(out["qdot"], want, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(out["e"], e, atol=0)
    np.testing.assert_allclose(out["eps"], ins["Pa_dot"] - J @ want, atol=1e-12)
    np.testing.assert_array_equal(out["J"], J.reshape(-1))
    # J J^+ = I for a full-row-rank J: the commanded rate realises the demanded one
    np.testing.assert_allclose(J @ out["qdot"], ins["Pd_dot"] + gamma * F + ins["zeta"],
                               atol=1e-12)


def test_damped_pinv_exact_when_well_conditioned():
    J = well_conditioned_j()
    np.testing.assert_allclose(damped_pinv(J, 1e-3, 1e-3), np.linalg.pinv(J), atol=1e-13)


@pytest.mark.parametrize("damping", [1e-3, 1e-2])
def test_damped_pinv_finite_and_bounded_for_singular_j(damping):
    J = well_conditioned_j()
    J[4] = J[3]  # rank 4
    P = damped_pinv(J, 1e-3, damping)
    assert np.all(np.isfinite(P))
    # damped least squares: every gain s / (s^2 + lambda^2) <= 1 / (2 lambda), and the exact
    # pinv's largest is 1 / s_min of the remaining rank
    assert np.linalg.norm(P, 2) <= 1 / (2 * damping) + 1e-9
    # on the range of J it still inverts: J P J - J has gains s lambda^2 / (s^2 + lambda^2)
    s = np.linalg.svd(J, compute_uv=False)
    s_pos = s[s > 1e-9]
    lam2 = damping**2  # s_min = 0, so lambda^2 = damping^2
    assert np.linalg.norm(J @ P @ J - J, 2) <= lam2 / s_pos.min() + 1e-12
    P0 = damped_pinv(np.zeros((5, 6)), 1e-3, damping)
    np.testing.assert_array_equal(P0, 0.0)


def test_damped_pinv_continuous_at_sigma_min():
    """lambda^2 = damping^2 (1 - (s/sigma_min)^2) is 0 at s = sigma_min: no jump."""
    base = well_conditioned_j()
    U, s, Vt = np.linalg.svd(base, full_matrices=False)
    for smin in (1e-3 * (1 + 1e-9), 1e-3 * (1 - 1e-9)):
        J = (U * np.r_[s[:4], smin]) @ Vt
        P = damped_pinv(J, 1e-3, 1e-3)
        np.testing.assert_allclose(P, np.linalg.pinv(J), rtol=1e-6)


def test_controller_finite_for_singular_j():
    J = well_conditioned_j()
    J[:, :] = np.outer(J[:, 0], np.ones(6))  # rank 1
    comp, params, state = make(J0=J.reshape(-1))
    ins = inputs(Pd=np.full(5, 0.1), Pd_dot=np.ones(5))
    out = comp.outputs(0.0, state, ins, params)
    assert np.all(np.isfinite(out["qdot"]))
    state = comp.advance(0.0, 1e-3, state, ins, params)
    assert np.all(np.isfinite(state["J"]))


def test_no_update_keeps_j0():
    J = well_conditioned_j()
    comp, params, state = make(J0=J.reshape(-1), update_jacobian=False)
    for k in range(20):
        ins = inputs(Pd_dot=RNG.standard_normal(5), Pa_dot=RNG.standard_normal(5),
                     Pa_ddot=RNG.standard_normal(5))
        state = comp.advance(k * 1e-3, 1e-3, state, ins, params)
    np.testing.assert_array_equal(state["J"], J)


@pytest.mark.parametrize("gamma", [5.0, 10.0])
def test_eq26_update_drives_eps_to_zero_with_consistent_data(gamma):
    """A fixed true Jacobian, measured consistently (Pa_dot = J_true qdot at the same instant,
    Pa_ddot its backward difference, paired with the controller's own backward-difference
    qddot). Eq. 25 then makes d/dt eps = -gamma eps along qdot: eps must decay like
    exp(-gamma t), and J qdot approach Pa_dot."""
    J_true = well_conditioned_j()
    J0 = J_true + 0.3 * RNG.standard_normal((5, 6))
    comp, params, state = make(activation="laf", gamma=gamma, J0=J0.reshape(-1))
    h, n = 1e-3, 1000
    pa_dot_prev, eps_norm = None, []
    for k in range(n):
        t = k * h
        pd_dot = np.array([np.sin(t), np.cos(2 * t), 0.5, np.sin(3 * t + 1), 1.0])
        ins = inputs(Pd_dot=pd_dot)
        qdot = comp.outputs(t, state, ins, params)["qdot"]
        pa_dot = J_true @ qdot
        pa_ddot = np.zeros(5) if pa_dot_prev is None else (pa_dot - pa_dot_prev) / h
        ins.update(Pa_dot=pa_dot, Pa_ddot=pa_ddot)
        eps_norm.append(np.linalg.norm(comp.outputs(t, state, ins, params)["eps"]))
        state = comp.advance(t, h, state, ins, params)
        pa_dot_prev = pa_dot
    eps_norm = np.array(eps_norm)
    assert eps_norm[0] > 0.1
    # the ZNN design formula: |eps(t)| = |eps(0)| exp(-gamma t) while eps is well above the
    # O(h) floor of the backward differences; 5 % for the discretisation
    for t_check in (0.05, 0.1, 0.2):
        k = int(round(t_check / h))
        assert eps_norm[k] / eps_norm[0] == pytest.approx(np.exp(-gamma * t_check), rel=0.05)
    # and after 1 s, two orders of magnitude down at least (J qdot -> Pa_dot)
    assert eps_norm[-1] < 1e-2 * eps_norm[0]


def test_inconsistent_pairing_is_not_silently_fine():
    """Sanity for the test above: feeding a Pa_dot that is *not* J_true qdot (e.g. the
    previous step's) keeps eps from decaying the same way -- the pairing matters."""
    J_true = well_conditioned_j()
    J0 = J_true + 0.3 * RNG.standard_normal((5, 6))
    comp, params, state = make(activation="laf", gamma=5.0, J0=J0.reshape(-1))
    h, prev_pa_dot, eps_last = 1e-3, np.zeros(5), None
    for k in range(1000):
        t = k * h
        ins = inputs(Pd_dot=np.array([np.sin(t), np.cos(2 * t), 0.5, np.sin(3 * t + 1), 1.0]))
        qdot = comp.outputs(t, state, ins, params)["qdot"]
        ins.update(Pa_dot=prev_pa_dot)
        eps_last = np.linalg.norm(ins["Pa_dot"] - state["J"] @ qdot)
        state = comp.advance(t, h, state, ins, params)
        prev_pa_dot = J_true @ qdot
    assert not np.isfinite(eps_last) or eps_last > 1e-3 or not np.all(np.isfinite(state["J"]))


@pytest.mark.parametrize("name,value", [("gamma", 0.0), ("gamma", -1.0), ("p", 4), ("p", 2),
                                        ("p", 1), ("xi", 1.5), ("xi", 1.999)])
def test_parameter_checks_name_the_parameter(name, value):
    comp = ZnnController()
    errs = comp.check(ZnnController.make_params({name: value}))
    assert len(errs) == 1 and errs[0].startswith(f"{name} ="), errs


def test_valid_parameter_edges():
    comp = ZnnController()
    for over in ({"p": 3}, {"p": 5}, {"xi": 2.0}, {"gamma": 1e-6}):
        assert comp.check(ZnnController.make_params(over)) == [], over


def test_qdot_zero_guard():
    """At rest (qdot = 0, the paths start and end at rest) qdot^+ is 0, so J stays finite and
    unchanged, even with a non-zero measured acceleration."""
    J = well_conditioned_j()
    comp, params, state = make(J0=J.reshape(-1))
    ins = inputs(Pa_ddot=np.ones(5), Pa_dot=np.ones(5))
    assert np.all(comp.outputs(0.0, state, ins, params)["qdot"] == 0)
    for k in range(3):
        state = comp.advance(k * 1e-3, 1e-3, state, ins, params)
    assert np.all(np.isfinite(state["J"]))
    np.testing.assert_array_equal(state["J"], J)


def test_qdot_tiny_guard_bounds_the_update():
    """|qdot^+| = |qdot| / (|qdot|^2 + eps^2) <= 1 / (2 eps): a tiny qdot cannot blow J up."""
    J = well_conditioned_j()
    comp, params, state = make(J0=J.reshape(-1), gamma=5.0)
    h = 1e-3
    ins = inputs(Pd_dot=np.full(5, 1e-12), Pa_ddot=np.ones(5))
    state = comp.advance(0.0, h, state, ins, params)
    qdot = state["qdot_prev"]
    assert 0 < np.linalg.norm(qdot) < 1e-10
    residual_bound = np.linalg.norm(np.ones(5)) + np.linalg.norm(J, 2) * 1e-9 + 1e-9
    bound = h * residual_bound / (2 * params["qdot_eps"])
    assert np.linalg.norm(state["J"] - J, 2) <= bound
    assert np.all(np.isfinite(state["J"]))


def test_first_step_has_zero_qddot():
    """The first step has no history: qddot = 0 (like the plant's Pa_ddot)."""
    J = well_conditioned_j()
    comp, params, state = make(J0=J.reshape(-1), gamma=2.0)
    ins = inputs(Pd_dot=np.ones(5), Pa_dot=np.zeros(5))
    qdot = comp.outputs(0.0, state, ins, params)["qdot"]
    new = comp.advance(0.0, 1e-3, state, ins, params)
    residual = -J @ qdot * 2.0  # Pa_ddot = 0, qddot = 0, gamma (Pa_dot - J qdot)
    want = J + 1e-3 * np.outer(residual, qdot / (qdot @ qdot + params["qdot_eps"] ** 2))
    np.testing.assert_allclose(new["J"], want, rtol=1e-13, atol=1e-15)
