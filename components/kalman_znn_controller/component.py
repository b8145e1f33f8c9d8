"""KalmanZnnController: the ZNN law (Eq. 28) on a Kalman estimate of J from high-passed
samples of the pose and the bellow lengths.

Per tick k, with the sample y_k = [Pa_k, q_k] and its first-order low-pass ybar_k
(time constant ``highpass_time`` T, s; the same filter on Pa and q):

    phi_k = q_k - qbar_k                  (m)   the bellow excursion, exact when q is
    z_k   = Pa_k - Pabar_k                (m, rad)            its pose excursion
    Kalman, rows of J a random walk, one normalised covariance P (6x6, 1/m^2) for all rows:
    K = P phi / (1 + phi' P phi);  J <- J + (z - J phi) K';  P <- P - K phi' P + h w I
    law:  v = J^+ (Pd_dot + gamma F(Pd - Pa) + zeta);  qdot = v, or v through a
    first-order low-pass of cutoff ``command_cutoff`` (Hz)

``w`` (``drift``, 1/(m^2 s)) sets how fast old data are forgotten, ``p0`` (1/m^2) how much
J0 is trusted. No rate of Pa is ever formed, so the sensor noise is not amplified by 1/h:
the regression pairs excursions of a few mm with the noise of one sample. See README.md.
"""

from __future__ import annotations

import numpy as np

from components.contract import Range, param
from components.znn.law import ZnnLaw, sampled_znn_ports

NPA, NQ = 5, 6
N = NPA + NQ  # one sample y = [Pa (5), q (6)]
_DROPPED = ("Pa_dot", "Pa_ddot", "qdot_eps")  # ideal-sensor inputs; no qdot^+ here


def _ports() -> tuple:
    return sampled_znn_ports(
        _DROPPED,
        q={"description": "Measured bellow lengths: the regressor of the Jacobian estimate"},
        eps={"description": "Jacobian residual of the high-passed samples over T, "
                            "((Pa - Pabar) - J (q - qbar)) / highpass_time",
             "depends_on": ("Pa", "q")},
        update_jacobian={"description": "Apply the Kalman update (False: J stays J0)"},
    ) + (
        param("highpass_time", "s", 0.2,
              "Time constant T of the first-order low-pass whose residual y - ybar forms "
              "the regression pair (> 0)", valid=Range(gt=0, finite=True)),
        param("p0", "1/m2", 1e4,
              "Initial normalised covariance of each row of J (P = p0 I; > 0)",
              valid=Range(gt=0, finite=True)),
        param("drift", "1/m2*s", 2e4,
              "Growth rate of P per second, the random walk of J (>= 0; 0: no forgetting)",
              valid=Range(ge=0, finite=True)),
        param("dq_min", "m", 0.0,
              "Excitation gate: no data update while |q - qbar| < dq_min (>= 0)",
              valid=Range(ge=0, finite=True)),
        param("command_cutoff", "Hz", 0.0,
              "First-order low-pass on the commanded rate (-3 dB, < 1/(2h); 0: off)",
              valid=Range(ge=0, finite=True, note="0: off; below 1/(2h)")),
    )


def kalman_step(J: np.ndarray, P: np.ndarray, phi: np.ndarray, z: np.ndarray,
                w_step: float) -> tuple[np.ndarray, np.ndarray]:
    """One update of the row-wise Kalman filter: J (5x6), P (6x6, 1/m^2), regressor phi
    (6, m), measurement z (5), process growth w_step (1/m^2). Returns (J, P) new."""
    Pphi = P @ phi
    K = Pphi / (1.0 + phi @ Pphi)
    J = J + np.outer(z - J @ phi, K)
    P = P - np.outer(K, Pphi)
    P = 0.5 * (P + P.T)
    P[np.diag_indices(NQ)] += w_step
    return J, P


def smoothing(h: float, time_constant: float) -> float:
    """Weight a of the first-order low-pass ybar <- ybar + a (y - ybar): 1 - exp(-h/T)."""
    return float(-np.expm1(-h / time_constant))


class KalmanZnnController(ZnnLaw):
    fmu_name = "KalmanZnnController"
    fmu_description = ("ZNN law (Wang et al. 2023, Eq. 28) on a Kalman estimate of the "
                       "Jacobian from high-passed samples of the pose and bellow lengths")
    ports = _ports()

    def initial_state(self, params):
        return {"J": np.array(params["J0"], dtype=float).reshape(5, 6),
                "P": params["p0"] * np.eye(NQ),
                "ybar": np.zeros(N),      # low-passed sample (Pa, q)
                "started": 0,             # 0 until the first sample set ybar
                "qdot_f": np.zeros(NQ),   # low-passed command (m/s)
                "h_cmd": 0.0}             # step the command filter was last run with (s)

    def _excursion(self, state, inputs) -> tuple[np.ndarray, np.ndarray]:
        """(phi, z): q - qbar (m) and Pa - Pabar; zero before the first sample."""
        y = np.concatenate([inputs["Pa"], inputs["q"]]).astype(float)
        if not state["started"]:
            return np.zeros(NQ), np.zeros(NPA)
        d = y - state["ybar"]
        return d[NPA:], d[:NPA]

    def _command(self, t, state, inputs, params) -> np.ndarray:
        v = self.law(t, state, inputs, params)
        fc, h = params["command_cutoff"], state["h_cmd"]
        if fc == 0 or h == 0:  # off, or before the first step: the law's own command
            return v
        b = smoothing(h, 1.0 / (2 * np.pi * fc))
        return state["qdot_f"] + b * (v - state["qdot_f"])

    def outputs(self, t, state, inputs, params):
        phi, z = self._excursion(state, inputs)
        J = state["J"]
        return {"qdot": self._command(t, state, inputs, params),
                "e": inputs["Pd"] - inputs["Pa"],
                "eps": (z - J @ phi) / params["highpass_time"],
                "J": J.reshape(-1).copy()}

    def advance(self, t, h, state, inputs, params):
        fc = params["command_cutoff"]
        if fc > 0 and not fc < 0.5 / h:
            raise ValueError(f"command_cutoff {fc!r} Hz must lie below the Nyquist "
                             f"frequency {0.5 / h:g} Hz of the step h = {h!r} s")
        qdot_f = self._command(t, state, inputs, params)
        J, P = state["J"], state["P"]
        y = np.concatenate([inputs["Pa"], inputs["q"]]).astype(float)
        if state["started"]:
            phi, z = self._excursion(state, inputs)
            if params["update_jacobian"]:
                if np.linalg.norm(phi) >= params["dq_min"]:
                    J, P = kalman_step(J, P, phi, z, h * params["drift"])
                else:
                    P = P + h * params["drift"] * np.eye(NQ)
            ybar = state["ybar"] + smoothing(h, params["highpass_time"]) * (y - state["ybar"])
        else:
            ybar = y
        return {"J": J, "P": P, "ybar": ybar, "started": 1, "qdot_f": qdot_f,
                "h_cmd": float(h)}
