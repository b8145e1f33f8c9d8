"""ModelBasedController: resolved-rate control with the known constant-curvature Jacobian.

The "known model" reference: the controller is given the plant's kinematic model and
geometry (``d``, ``m0``, ``m1``, ``m2``, ``b0``, and the base ``attitude``, 0 in the
paper) and evaluates the true Jacobian at the measured bellow lengths ``q``:

    J    = dPa/dq (q)        (CabinRobot kinematics, Eqs. 1-17, with the CM-conserving base)
    qdot = J^+ (Pd_dot + gamma (Pd - Pa) + zeta)

with ``J^+`` the damped pseudo-inverse shared with the ZNN controller. The paper's point is
that the ZNN controller does not need this model; this component shows what having it buys.

Feedthrough: unlike the model-free controllers, ``qdot``, ``eps`` and ``J`` depend directly
on the ``q`` input (declared in ``depends_on``). The plant's ``q`` output depends on its
state only, so this adds no cycle. ``J0`` is accepted (same port set) and unused.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from components.contract import Component, Kind, Range, State, param
from components.controllers import controller_ports, damped_pinv
from components.robot.kinematics import ArmGeometry, forward

_Q_FEEDTHROUGH = ("qdot", "eps", "J")


def _with_q_feedthrough(ports: tuple) -> tuple:
    """The shared controller ports with ``q`` added to the dependencies of qdot, eps and J."""
    return tuple(
        dataclasses.replace(p, depends_on=tuple(p.depends_on) + ("q",))
        if p.kind is Kind.OUTPUT and p.name in _Q_FEEDTHROUGH else p
        for p in ports)


class ModelBasedController(Component):
    fmu_name = "ModelBasedController"
    # read only for the eps diagnostic: a plant without a pose rate may leave them unwired
    diagnostic_inputs = ("Pa_dot", "Pa_ddot")
    fmu_description = ("Known-model resolved-rate tracking controller: constant-curvature "
                       "Jacobian of the measured bellow lengths (reference for the ZNN)")
    ports = _with_q_feedthrough(controller_ports((
        param("d", "m", 0.05, "Model: bellow distance from the section axis", valid=Range(gt=0)),
        param("m0", "kg", 5.0, "Model: base mass", valid=Range(gt=0)),
        param("m1", "kg", 0.5, "Model: section 1 mass", valid=Range(gt=0)),
        param("m2", "kg", 0.5, "Model: section 2 mass", valid=Range(gt=0)),
        param("b0", "m", (0.0, 0.0, 0.1), "Model: base CM to arm root, base frame", size=3,
              valid=Range(finite=True)),
        param("attitude", "rad", 0.0, "Model: base attitude (alpha, beta, theta), Eq. 6",
              size=3, valid=Range(ge=-np.pi, le=np.pi)),
    )))

    def __init__(self) -> None:
        self._memo: tuple[bytes, np.ndarray, np.ndarray] | None = None

    @staticmethod
    def geometry(params: Mapping[str, Any]) -> ArmGeometry:
        return ArmGeometry(d=params["d"], m0=params["m0"], m1=params["m1"], m2=params["m2"],
                           b0=tuple(float(v) for v in params["b0"]))

    def initial_state(self, params: Mapping[str, Any]) -> State:
        return {}

    def jacobian(self, q: np.ndarray, params: Mapping[str, Any]) -> tuple[np.ndarray,
                                                                          np.ndarray]:
        """Model Jacobian (5x6; m/m rows 1-3, rad/m rows 4-5) at q (m) and its J^+."""
        geo = self.geometry(params)
        att = np.asarray(params["attitude"], dtype=float)
        key = q.tobytes() + att.tobytes() + repr(geo).encode() + repr(
            (params["sigma_min"], params["damping"])).encode()
        if self._memo is None or self._memo[0] != key:
            J = forward(np.asarray(q, dtype=float), att, geo, jacobian=True).J
            self._memo = (key, J, damped_pinv(J, params["sigma_min"], params["damping"]))
        return self._memo[1], self._memo[2]

    def outputs(self, t, state, inputs, params):
        J, J_pinv = self.jacobian(inputs["q"], params)
        v = inputs["Pd_dot"] + params["gamma"] * (inputs["Pd"] - inputs["Pa"]) + inputs["zeta"]
        qdot = J_pinv @ v
        return {"qdot": qdot, "e": inputs["Pd"] - inputs["Pa"],
                "eps": inputs["Pa_dot"] - J @ qdot, "J": J.reshape(-1).copy()}

    def advance(self, t, h, state, inputs, params):
        return {}
