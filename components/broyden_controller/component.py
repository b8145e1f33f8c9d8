"""BroydenController: model-less resolved-rate control with a Broyden rank-one Jacobian update.

Control law (resolved rate, linear gain):
    qdot = J^+ (Pd_dot + gamma (Pd - Pa) + zeta)
with ``J^+`` the damped pseudo-inverse shared with the ZNN controller (``damped_pinv``).

Jacobian update (Broyden's "good" rank-one secant update), applied in ``advance`` at t_k
from the measured pose change and the bellow change since the last update point r:
    dPa = Pa_k - Pa_r
    dq  = sum_{j=r}^{k-1} h_j qdot_j     (dq_source = "command": commanded change)
        = q_k - q_r                      (dq_source = "measured": the q input)
    J  += update_gain (dPa - J dq) dq^T / (dq^T dq + dq_eps^2)
With ``update_gain = 1`` and ``dq_eps = 0`` the new J meets the secant condition
``J_new dq = dPa`` exactly and changes J least (in the Frobenius norm) among all matrices
that do. The update point r advances when ``|dq| >= dq_min`` (``dq_min = 0``: every step),
so a secant can span several steps when the bellows barely move.

The update at t_k runs in ``advance``, after ``qdot_k`` has been sent with the J of the
state, so the J behind ``qdot_k`` holds the secants measured up to t_{k-1}, and the ``J``
output depends on the state only (as the shared port set declares).

State: ``J`` (5x6), the reference pose ``Pa_ref`` (m, rad) and bellows ``q_ref`` (m) at the
last update point, the commanded change ``dq_cmd`` (m) accumulated since then, and
``started`` (0 until the first ``advance`` has stored a reference).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from components.contract import Component, Range, State, Type, param
from components.controllers import controller_ports, damped_pinv


class BroydenController(Component):
    fmu_name = "BroydenController"
    # read only for the eps diagnostic: a plant without a pose rate may leave them unwired
    diagnostic_inputs = ("Pa_dot", "Pa_ddot")
    fmu_description = ("Model-less resolved-rate tracking controller with a Broyden rank-one "
                       "secant Jacobian update (baseline for the ZNN controller)")
    ports = controller_ports((
        param("update_gain", "1", 1.0, "Broyden relaxation factor (0: J stays J0; 1: classic)",
              valid=Range(ge=0, le=1)),
        param("dq_eps", "m", 1e-7, "Regulariser of dq^T dq + dq_eps^2 (>= 0)", valid=Range(ge=0)),
        param("dq_min", "m", 0.0, "Smallest |dq| that triggers an update (>= 0; 0: every step)",
              valid=Range(ge=0)),
        param("dq_source", "1", "command",
              "Bellow change in the secant: command (sum h qdot) or measured (q input)",
              type=Type.STRING, choices=("command", "measured")),
    ))

    def initial_state(self, params: Mapping[str, Any]) -> State:
        return {"J": np.array(params["J0"], dtype=float).reshape(5, 6),
                "Pa_ref": np.zeros(5), "q_ref": np.zeros(6), "dq_cmd": np.zeros(6),
                "started": 0}

    def law(self, state: State, inputs: Mapping[str, Any], params: Mapping[str, Any]):
        """Commanded bellow rates (m/s)."""
        v = inputs["Pd_dot"] + params["gamma"] * (inputs["Pd"] - inputs["Pa"]) + inputs["zeta"]
        return damped_pinv(state["J"], params["sigma_min"], params["damping"]) @ v

    def outputs(self, t, state, inputs, params):
        qdot = self.law(state, inputs, params)
        J = state["J"]
        return {"qdot": qdot, "e": inputs["Pd"] - inputs["Pa"],
                "eps": inputs["Pa_dot"] - J @ qdot, "J": J.reshape(-1).copy()}

    @staticmethod
    def broyden(J: np.ndarray, dq: np.ndarray, dPa: np.ndarray, gain: float,
                dq_eps: float) -> np.ndarray:
        """One rank-one secant update of J (5x6) for the change dq (m) -> dPa (m, rad)."""
        den = float(dq @ dq) + dq_eps * dq_eps
        if gain == 0 or den == 0:
            return J
        return J + (gain / den) * np.outer(dPa - J @ dq, dq)

    def advance(self, t, h, state, inputs, params):
        J = state["J"]
        Pa, q = inputs["Pa"], inputs["q"]
        if not state["started"]:
            Pa_ref, q_ref, dq_cmd = Pa.copy(), q.copy(), np.zeros(6)
        else:
            Pa_ref, q_ref = state["Pa_ref"], state["q_ref"]
            dq_cmd = state["dq_cmd"]
            dq = dq_cmd if params["dq_source"] == "command" else q - q_ref
            if float(np.linalg.norm(dq)) >= params["dq_min"]:
                J = self.broyden(J, dq, Pa - Pa_ref, params["update_gain"], params["dq_eps"])
                Pa_ref, q_ref, dq_cmd = Pa.copy(), q.copy(), np.zeros(6)
        qdot = self.law({"J": state["J"]}, inputs, params)   # the command sent over this step
        return {"J": J, "Pa_ref": Pa_ref, "q_ref": q_ref, "dq_cmd": dq_cmd + h * qdot,
                "started": 1}
