"""The ZNN shared by both formulations (ZnnController, CausalZnnController): the port set,
the parameter checks, the control law (Eq. 28) and one Euler step of the Jacobian update
(Eq. 26). The formulations differ only in what they feed Eq. 26 (see their READMEs).

Guards:
- ``qdot^+ = qdot^T / (|qdot|^2 + qdot_eps^2)``: a damped row pseudo-inverse, so Jdot -> 0
  smoothly as qdot -> 0 (the paths start and end at rest).
- ``J^+`` is damped least squares through the SVD (``components.controllers.damped_pinv``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from components.contract import Component, Range, Type, param
from components.controllers import controller_ports, damped_pinv
from components.znn.activation import activation

ZNN_PORTS = controller_ports((
    param("activation", "1", "psaf", "Activation function: laf (Eq. 22) or psaf (Eq. 23)",
          type=Type.STRING, choices=("laf", "psaf")),
    param("p", "1", 3, "PSAF power (odd, >= 3)", type=Type.INTEGER, valid=Range(ge=3, odd=True)),
    param("xi", "1", 3.0, "PSAF sigmoid steepness (>= 2)", valid=Range(ge=2)),
    param("update_jacobian", "1", True, "Apply the Eq. 26 update (False: J stays J0)",
          type=Type.BOOLEAN),
    param("qdot_eps", "m/s", 1e-6, "Damping of qdot^+ near qdot = 0 (> 0)", valid=Range(gt=0)),
))


def sampled_znn_ports(drop: tuple[str, ...], **changes: Mapping[str, Any]) -> tuple:
    """ZNN_PORTS for a formulation that estimates J from sampled data: without the ports
    ``drop`` (the ideal-sensor inputs it does not take), and each port named in
    ``changes`` with those fields replaced (its own description, dependencies)."""
    return tuple(replace(p, **changes.get(p.name, {})) for p in ZNN_PORTS
                 if p.name not in drop)


class ZnnLaw(Component):
    """The ZNN's checks, law and update step; a formulation adds its state and ``advance``."""

    ports = ZNN_PORTS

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

    @staticmethod
    def eq26_step(J: np.ndarray, h: float, pa_dot: np.ndarray, pa_ddot: np.ndarray,
                  qdot: np.ndarray, qddot: np.ndarray, params: Mapping[str, Any]) -> np.ndarray:
        """One forward-Euler step (h in s) of Eq. 26 with the damped qdot^+:
        J + h (Pa_ddot - J qddot + gamma (Pa_dot - J qdot)) qdot^+."""
        residual = pa_ddot - J @ qddot + params["gamma"] * (pa_dot - J @ qdot)
        qdot_pinv = qdot / (qdot @ qdot + params["qdot_eps"] ** 2)
        return J + h * np.outer(residual, qdot_pinv)
