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

from collections.abc import Mapping
from typing import Any

import numpy as np

from components.contract import Component, Type, check_range, param
from components.controllers import check_controller_common, controller_ports, damped_pinv

from .activation import activation


class ZnnController(Component):
    fmu_name = "ZnnController"
    fmu_description = ("Zeroing-neural-network model-free tracking controller with online "
                       "Jacobian estimation, LAF or PSAF (Wang et al. 2023, Eqs. 21-28)")
    ports = controller_ports((
        param("activation", "1", "psaf", "Activation function: laf (Eq. 22) or psaf (Eq. 23)",
              type=Type.STRING, choices=("laf", "psaf")),
        param("p", "1", 3, "PSAF power (odd, >= 3)", type=Type.INTEGER),
        param("xi", "1", 3.0, "PSAF sigmoid steepness (>= 2)"),
        param("update_jacobian", "1", True, "Apply the Eq. 26 update (False: J stays J0)",
              type=Type.BOOLEAN),
        param("qdot_eps", "m/s", 1e-6, "Damping of qdot^+ near qdot = 0 (> 0)"),
    ))

    def __init__(self) -> None:
        # outputs() runs twice per step and advance() once with the same J and law inputs:
        # keep the last J^+ (an SVD) and the last law result
        self._pinv: tuple | None = None  # (key, J^+)
        self._law: tuple | None = None   # (key, qdot)

    def pinv(self, J: np.ndarray, params: Mapping[str, Any]) -> np.ndarray:
        """``damped_pinv(J, sigma_min, damping)``, memoised on J and those parameters."""
        key = (J.tobytes(), params["sigma_min"], params["damping"])
        if self._pinv is None or self._pinv[0] != key:
            self._pinv = (key, damped_pinv(J, params["sigma_min"], params["damping"]))
        return self._pinv[1]

    def check(self, params: Mapping[str, Any]) -> list[str]:
        errs = self.check_choices(params)
        check_range(errs, "gamma", params["gamma"], params["gamma"] > 0, "gamma > 0")
        p = params["p"]
        check_range(errs, "p", p, p >= 3 and p % 2 == 1, "odd integer p >= 3")
        check_range(errs, "xi", params["xi"], params["xi"] >= 2, "xi >= 2")
        check_range(errs, "qdot_eps", params["qdot_eps"], params["qdot_eps"] > 0, "> 0 m/s")
        check_controller_common(errs, params)
        return errs

    def initial_state(self, params):
        return {"J": np.array(params["J0"], dtype=float).reshape(5, 6),
                "qdot_prev": np.zeros(6), "h_prev": 0.0}

    def law(self, t, state, inputs, params) -> np.ndarray:
        """Eq. 28: commanded bellow rates (m/s). Memoised on J, the law's inputs and
        parameters (it does not depend on t); returns a fresh array."""
        J, Pd, Pa, Pd_dot, zeta = (np.asarray(x, dtype=float) for x in (
            state["J"], inputs["Pd"], inputs["Pa"], inputs["Pd_dot"], inputs["zeta"]))
        key = (J.tobytes(), Pd.tobytes(), Pa.tobytes(), Pd_dot.tobytes(), zeta.tobytes(),
               params["activation"], params["p"], params["xi"], params["gamma"],
               params["sigma_min"], params["damping"])
        if self._law is None or self._law[0] != key:
            F = activation(params["activation"], Pd - Pa, params["p"], params["xi"])
            v = Pd_dot + params["gamma"] * F + zeta
            self._law = (key, self.pinv(J, params) @ v)
        return self._law[1].copy()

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

    @staticmethod
    def eq26_step(J: np.ndarray, h: float, pa_dot: np.ndarray, pa_ddot: np.ndarray,
                  qdot: np.ndarray, qddot: np.ndarray, params: Mapping[str, Any]) -> np.ndarray:
        """One forward-Euler step (h in s) of Eq. 26 with the damped qdot^+:
        J + h (Pa_ddot - J qddot + gamma (Pa_dot - J qdot)) qdot^+."""
        residual = pa_ddot - J @ qddot + params["gamma"] * (pa_dot - J @ qdot)
        qdot_pinv = qdot / (qdot @ qdot + params["qdot_eps"] ** 2)
        return J + h * np.outer(residual, qdot_pinv)


__all__ = ["ZnnController"]
