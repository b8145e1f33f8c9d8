"""Tier 1: model-free J(0) calibration through the plant's ports (docs/design.md §7.4)."""

from __future__ import annotations

import numpy as np
import pytest

from components.cabin_robot.component import CabinRobot
from components.cabin_robot.kinematics import ArmGeometry, forward
from components.controllers import J0_DEFAULT
from orchestrator.cosim.calibration import calibrate_jacobian
from orchestrator.cosim.units import InProcessUnit, UnitError

Q0 = np.array(CabinRobot.default_params()["q0"])
DELTA = 1e-4


def fk_central_difference(q, delta=DELTA):
    geo, att = ArmGeometry(), np.zeros(3)
    J = np.zeros((5, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = delta
        J[:, j] = (forward(q + dq, att, geo).Pa - forward(q - dq, att, geo).Pa) / (2 * delta)
    return J


def plant(params=None, cls=InProcessUnit):
    u = cls("plant", CabinRobot)
    u.setup(0.0, params or {})
    return u


def all_outputs(u):
    return u.get_real(u.vrs(u.outputs())).copy()


def test_calibration_equals_fk_central_difference():
    u = plant()
    J = calibrate_jacobian(u, 0.0, h=1e-3, delta=DELTA)
    # the plant integrates q + h (delta / h): rounding ~ 1e-17 m, / 2 delta -> ~1e-13
    np.testing.assert_allclose(J, fk_central_difference(Q0), rtol=0, atol=1e-10)


def test_calibration_at_another_q_and_step():
    q = np.array([0.18, 0.22, 0.2, 0.21, 0.17, 0.23])
    u = plant({f"q0[{i + 1}]": v for i, v in enumerate(q)})
    J = calibrate_jacobian(u, 2.5, h=1e-2, delta=DELTA)
    np.testing.assert_allclose(J, fk_central_difference(q), rtol=0, atol=1e-10)


def test_calibration_leaves_plant_unchanged():
    u = plant()
    # take the plant off its initial state first, so restore is not trivially "initial"
    qdot_vr = u.vrs(u.port_names("qdot"))
    u.set_real(qdot_vr, np.array([1e-3, -2e-3, 0, 0, 1e-3, 0]))
    u.do_step(0.0, 1e-3)
    u.set_real(qdot_vr, np.zeros(6))
    q_before = u.state["q"].copy()
    out_before = all_outputs(u)
    time_before = u.time
    calibrate_jacobian(u, u.time)
    np.testing.assert_array_equal(u.state["q"], q_before)
    np.testing.assert_array_equal(all_outputs(u), out_before)
    assert u.time == time_before
    np.testing.assert_array_equal(u.get_real(qdot_vr), np.zeros(6))


def test_j0_default_is_the_calibration_at_q0():
    """J0_DEFAULT is printed to 6 decimals: it must round-trip to the calibration."""
    J = calibrate_jacobian(plant(), 0.0)
    np.testing.assert_allclose(np.array(J0_DEFAULT).reshape(5, 6), J, rtol=0, atol=5e-7 + 1e-12)


class NoStateUnit(InProcessUnit):
    can_get_state = False

    def get_state(self):  # pragma: no cover - must not be called
        raise AssertionError("calibration must not try to save the state")


def test_calibration_refuses_a_plant_without_state_and_leaves_it_alone():
    """Driving back would move the plant's clock and internal dynamics on."""
    u = plant(cls=NoStateUnit)
    before = u.get_real(np.arange(len(u.variables))).copy()
    with pytest.raises(UnitError, match="cannot save and restore its state.*J0"):
        calibrate_jacobian(u, 0.0)
    np.testing.assert_array_equal(u.get_real(np.arange(len(u.variables))), before)
    np.testing.assert_array_equal(u.state["q"], Q0)
