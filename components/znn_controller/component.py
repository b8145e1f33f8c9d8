"""ZnnController: model-free tracking with an online ZNN Jacobian estimate (Eqs. 21-28).

Control law (Eq. 28):  qdot = J^+ (Pd_dot + gamma F(Pd - Pa) + zeta)
Jacobian update (Eq. 26, forward Euler over the step):
    Jdot = (Pa_ddot - J qddot + gamma (Pa_dot - J qdot)) qdot^+
with ``qddot`` the backward difference of the commanded rate (0 at the first step, which has
no history, matching the plant's ``Pa_ddot``).

Guards (both documented in the README):
- ``qdot^+ = qdot^T / (|qdot|^2 + qdot_eps^2)``: a damped row pseudo-inverse, so Jdot -> 0
  smoothly as qdot -> 0 (the paths start and end at rest).
- ``J^+`` is damped least squares through the SVD, ``V diag(s / (s^2 + lambda^2)) U^T``,
  with ``lambda^2 = damping^2 (1 - (s_min/sigma_min)^2)`` only when the smallest singular
  value ``s_min`` drops below ``sigma_min``; otherwise the exact Moore-Penrose inverse.
"""

from __future__ import annotations

import numpy as np

from components.znn.law import ZNN_PORTS, ZnnLaw


class ZnnController(ZnnLaw):
    fmu_name = "ZnnController"
    fmu_description = ("Zeroing-neural-network model-free tracking controller with online "
                       "Jacobian estimation, LAF or PSAF (Wang et al. 2023, Eqs. 21-28)")
    ports = ZNN_PORTS

    def initial_state(self, params):
        return {"J": np.array(params["J0"], dtype=float).reshape(5, 6),
                "qdot_prev": np.zeros(6), "h_prev": 0.0}

    def outputs(self, t, state, inputs, params):
        qdot = self.law(t, state, inputs, params)
        J = state["J"]
        return {"qdot": qdot, "e": inputs["Pd"] - inputs["Pa"],
                "eps": inputs["Pa_dot"] - J @ qdot, "J": J.reshape(-1).copy()}

    def advance(self, t, h, state, inputs, params):
        qdot = self.law(t, state, inputs, params)
        J = state["J"]
        if params["update_jacobian"]:
            h_prev = state["h_prev"]
            qddot = (qdot - state["qdot_prev"]) / h_prev if h_prev > 0 else np.zeros(6)
            J = self.eq26_step(J, h, inputs["Pa_dot"], inputs["Pa_ddot"], qdot, qddot, params)
        return {"J": J, "qdot_prev": qdot, "h_prev": float(h)}


__all__ = ["ZnnController"]
