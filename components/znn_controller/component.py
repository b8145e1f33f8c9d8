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

from components.cabin_robot.component import PA_DOT_UNITS, PA_UNITS
from components.contract import Component, Kind, Type, check_range, inp, out, param

from .activation import activation

# J(0) of CabinRobot at its default q0, from the model-free calibration
# (orchestrator.cosim.calibration, central differences of +-0.1 mm, printed to 6 decimals);
# a test checks it is still what the calibration gives.
J0_DEFAULT = (
    0.034325, 3.129953, -3.061303, 0.108971, 1.154682, -0.936739,
    -3.664261, 1.832131, 1.832131, -1.299671, 0.649835, 0.649835,
    0.288989, -0.626233, 1.204211, 0.299529, -0.126108, 0.725167,
    -28.080149, 14.040193, 14.040193, -29.654722, 14.827480, 14.827480,
    0.000000, -11.546994, 11.546994, 0.000000, -11.546994, 11.546994,
)


def controller_ports(extra: tuple = ()) -> tuple:
    """The port set every controller shares (ZNN, Broyden, model-based), plus ``extra``."""
    return (
        inp("Pd", PA_UNITS, 0.0, "Desired pose [x, y, z, alpha1, alpha2]", size=5),
        inp("Pd_dot", PA_DOT_UNITS, 0.0, "Desired pose rate", size=5),
        inp("Pa", PA_UNITS, 0.0, "Measured pose", size=5),
        inp("Pa_dot", PA_DOT_UNITS, 0.0, "Measured pose rate", size=5),
        inp("Pa_ddot", ("m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2"), 0.0,
            "Measured pose acceleration", size=5),
        inp("zeta", PA_DOT_UNITS, 0.0, "Additive noise in the control law, Eq. 27", size=5),
        inp("q", "m", 0.0, "Measured bellow lengths (unused by the model-free law)", size=6),
        out("qdot", "m/s", "Commanded bellow length rates", size=6,
            depends_on=("Pd", "Pd_dot", "Pa", "zeta")),
        out("e", PA_UNITS, "Tracking error Pd - Pa, Eq. 18", size=5, depends_on=("Pd", "Pa")),
        out("eps", PA_DOT_UNITS, "Jacobian residual Pa_dot - J qdot, Eq. 24", size=5,
            depends_on=("Pd", "Pd_dot", "Pa", "zeta", "Pa_dot")),
        out("J", "1", "Jacobian estimate, row-major 5x6 (m/m rows 1-3, rad/m rows 4-5)",
            size=30),
        param("gamma", "1/s", 5.0, "ZNN gain (> 0)"),
        param("J0", "1", J0_DEFAULT, "Initial Jacobian estimate, row-major 5x6", size=30),
        param("sigma_min", "1", 1e-3, "Singular value below which J^+ is damped (> 0)"),
        param("damping", "1", 1e-3, "Largest damping lambda of J^+ (>= 0)"),
        *extra,
    )


def damped_pinv(J: np.ndarray, sigma_min: float, damping: float) -> np.ndarray:
    """Moore-Penrose inverse, damped when the smallest singular value is below sigma_min."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smin = s[-1]
    lam2 = damping**2 * (1.0 - (smin / sigma_min) ** 2) if smin < sigma_min else 0.0
    return (Vt.T * (s / (s * s + lam2))) @ U.T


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


def check_controller_common(errs: list[str], params: Mapping[str, Any]) -> None:
    """Range checks shared by every controller with the common port set."""
    check_range(errs, "sigma_min", params["sigma_min"], params["sigma_min"] > 0, "> 0")
    check_range(errs, "damping", params["damping"], params["damping"] >= 0, ">= 0")
    J0 = np.asarray(params["J0"])
    check_range(errs, "J0", "all zero", bool(np.any(J0 != 0)) and bool(np.all(np.isfinite(J0))),
                "finite and not all zero (give it or calibrate it from the plant)")


__all__ = ["ZnnController", "controller_ports", "damped_pinv", "Kind"]
