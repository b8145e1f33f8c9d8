"""Disturbance: the additive noise zeta of Eq. 27, entering the ZNN law (Eq. 28).

- none: ``zeta = 0``
- sinusoidal: ``zeta = amplitude sin(2 pi frequency t) mask`` (paper: 0.005 sin(5 pi t/Td),
  i.e. frequency = 2.5/Td = 0.125 Hz)
- abrupt: ``zeta = amplitude mask`` for ``onset <= t < onset + duration``, else 0
  (paper: 0.04; onset, duration and mask are not given there)
- gaussian: ``zeta = sigma N(0, 1) mask``, a fresh sample per communication step from the
  counter-based generator ``components.noise`` keyed by ``(seed, step index, row)``, so runs
  and restored states repeat exactly and the native FMU draws the same numbers.

Units: m/s on the position rows, rad/s on the angle rows (zeta is added to Pd_dot).
"""

from __future__ import annotations

import numpy as np

from components import noise
from components.contract import Component, Range, Type, out, param
from components.pose import PA_DOT_UNITS


class Disturbance(Component):
    fmu_name = "Disturbance"
    fmu_description = "Additive control-law noise zeta (Eq. 27): none, sinusoidal, abrupt, gaussian"
    ports = (
        out("zeta", PA_DOT_UNITS, "Noise added inside the ZNN law", size=5),
        param("kind", "1", "none", "none, sinusoidal, abrupt or gaussian", type=Type.STRING,
              choices=("none", "sinusoidal", "abrupt", "gaussian")),
        param("amplitude", "1", 0.005, "Sinusoid or step amplitude (m/s or rad/s per row)"),
        param("frequency", "Hz", 0.125, "Sinusoid frequency", valid=Range(ge=0)),
        param("onset", "s", 10.0, "Abrupt noise start time"),
        param("duration", "s", 1.0, "Abrupt noise length", valid=Range(ge=0)),
        param("sigma", "1", 0.001, "Gaussian standard deviation (m/s or rad/s per row)",
              valid=Range(ge=0)),
        param("mask", "1", (1.0, 1.0, 1.0, 0.0, 0.0), "Gain per component of zeta", size=5),
        param("seed", "1", 0, "Gaussian generator seed", type=Type.INTEGER, valid=Range(ge=0)),
    )

    def initial_state(self, params):
        return {"step": 0, "sample": self._draw(params, 0)}

    def _draw(self, params, step: int) -> np.ndarray:
        if params["kind"] != "gaussian":
            return np.zeros(5)
        return noise.gauss_vector(params["seed"], step, 5)

    def outputs(self, t, state, inputs, params):
        kind, mask = params["kind"], params["mask"]
        if kind == "sinusoidal":
            zeta = params["amplitude"] * np.sin(2 * np.pi * params["frequency"] * t) * mask
        elif kind == "abrupt":
            on = params["onset"] <= t < params["onset"] + params["duration"]
            zeta = params["amplitude"] * mask if on else np.zeros(5)
        elif kind == "gaussian":
            zeta = params["sigma"] * state["sample"] * mask
        else:
            zeta = np.zeros(5)
        return {"zeta": zeta}

    def advance(self, t, h, state, inputs, params):
        step = state["step"] + 1
        return {"step": step, "sample": self._draw(params, step)}
