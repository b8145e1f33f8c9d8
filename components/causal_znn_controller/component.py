"""CausalZnnController: the ZNN of Eqs. 21-28 fed only by sampled sensors (Pa and q).

The control law (Eq. 28) and its guards are the shared ZNN's (``components.znn``). The
Jacobian update (Eq. 26) uses rates estimated from the samples instead of the plant's
ideal ``Pa_dot``/``Pa_ddot``.
With ``y_k = [Pa_k, q_k]`` (optionally low-passed) and ``h1 = t_k - t_{k-1}``,
``h2 = t_{k-1} - t_{k-2}``:

    Pa_dot ~ (Pa_k - Pa_{k-1}) / h1,          qdot_m ~ (q_k - q_{k-1}) / h1
    Pa_ddot, qddot_m: second differences of the same three samples (estimator.py)
    J_{k+1} = J_k + h (Pa_ddot - J qddot_m + gamma (Pa_dot - J qdot_m)) qdot_m^+

The pose change and the bellow change belong to the same interval, so a transport delay,
a Jacobi master or a bellow lag does not break the pairing. No update before three
samples (k >= 2); ``eps`` is 0 at k = 0. See README.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from components.contract import Range, State, Type, param
from components.znn.law import ZnnLaw, sampled_znn_ports

from .estimator import (
    backward_difference,
    lowpass_sos,
    lowpass_start,
    lowpass_step,
    second_difference,
)

NPA, NQ = 5, 6
N = NPA + NQ  # one sample y = [Pa (5), q (6)]
_DROPPED = ("Pa_dot", "Pa_ddot")  # the ideal-sensor inputs of the paper formulation


def _ports() -> tuple:
    return sampled_znn_ports(
        _DROPPED,
        q={"description": "Measured bellow lengths: their backward difference is the applied "
                          "bellow rate of Eq. 26"},
        eps={"description": "Jacobian residual over the last interval, "
                            "(Pa_k - Pa_k-1)/h - J (q_k - q_k-1)/h, Eq. 24",
             "depends_on": ("Pa", "q")},
    ) + (
        param("filter_cutoff", "Hz", 0.0,
              "Butterworth low-pass on the sampled Pa and q before differencing "
              "(-3 dB frequency, < 1/(2h); 0: off)",
              valid=Range(ge=0, finite=True, note="0: off; below 1/(2h)")),
        param("filter_order", "1", 2, "Order of that low-pass (1..8)", type=Type.INTEGER,
              valid=Range(ge=1, le=8)),
    )


class CausalZnnController(ZnnLaw):
    fmu_name = "CausalZnnController"
    fmu_description = ("ZNN model-free tracking controller (Wang et al. 2023, Eqs. 21-28) "
                       "whose Jacobian update uses only the sampled pose and bellow lengths")
    ports = _ports()

    def __init__(self) -> None:
        super().__init__()
        self._sample_memo: tuple | None = None  # (key, (y, zi))

    def initial_state(self, params):
        return {"J": np.array(params["J0"], dtype=float).reshape(5, 6),
                "samples": 0,              # samples seen so far, capped at 2
                "y1": np.zeros(N), "y2": np.zeros(N),  # y_{k-1}, y_{k-2}
                "h1": 0.0, "h2": 0.0,      # t_k - t_{k-1}, t_{k-1} - t_{k-2} (s)
                "zi": np.zeros((0, 2, N)),  # low-pass delay line (empty while off/unstarted)
                "filter_h": 0.0}           # sample period the low-pass is designed for (s)

    # --- the sample y_k and the estimates ----------------------------------------------
    def sample(self, state: State, inputs: Mapping[str, Any], params: Mapping[str, Any],
               h: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(y_k, the low-pass state after y_k). ``h`` (s) designs the filter at the first
        sample; memoised (outputs() runs twice per step and advance() once)."""
        x = np.concatenate([inputs["Pa"], inputs["q"]]).astype(float)
        if params["filter_cutoff"] == 0:
            return x, state["zi"]
        fh = state["filter_h"] or h
        key = (x.tobytes(), state["zi"].tobytes(), fh, params["filter_cutoff"],
               params["filter_order"])
        if self._sample_memo is None or self._sample_memo[0] != key:
            sos = lowpass_sos(params["filter_cutoff"], params["filter_order"], fh)
            zi = state["zi"] if state["zi"].size else lowpass_start(sos, x)
            self._sample_memo = (key, lowpass_step(sos, zi, x))
        y, zi = self._sample_memo[1]
        return y.copy(), zi

    def outputs(self, t, state, inputs, params):
        qdot = self.law(t, state, inputs, params)
        J = state["J"]
        if state["samples"] >= 1:
            rate = backward_difference(self.sample(state, inputs, params)[0], state["y1"],
                                       state["h1"])
            eps = rate[:NPA] - J @ rate[NPA:]
        else:  # one sample: no rate yet
            eps = np.zeros(NPA)
        return {"qdot": qdot, "e": inputs["Pd"] - inputs["Pa"], "eps": eps,
                "J": J.reshape(-1).copy()}

    def advance(self, t, h, state, inputs, params):
        filter_h = state["filter_h"]
        if params["filter_cutoff"] > 0:
            if filter_h == 0:
                filter_h = float(h)
            elif abs(h - filter_h) > 1e-9 * filter_h:
                raise ValueError("filter_cutoff > 0 needs a constant communication step: "
                                 f"the low-pass is designed for h = {filter_h!r} s, "
                                 f"this step is {h!r} s")
        y, zi = self.sample(state, inputs, params, filter_h or None)
        J = state["J"]
        n = state["samples"]
        if params["update_jacobian"] and n >= 2:
            y1, y2, h1, h2 = state["y1"], state["y2"], state["h1"], state["h2"]
            rate = backward_difference(y, y1, h1)
            acc = second_difference(y, y1, y2, h1, h2)
            J = self.eq26_step(J, h, rate[:NPA], acc[:NPA], rate[NPA:], acc[NPA:], params)
        return {"J": J, "samples": min(n + 1, 2), "y1": y, "y2": state["y1"].copy(),
                "h1": float(h), "h2": state["h1"], "zi": zi, "filter_h": filter_h}
