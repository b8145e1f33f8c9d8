"""Test-only component that raises inside ``advance`` (or ``outputs``) from a given time.

Exported with the same generic adapter as the real components (it lives outside the
``components`` package, so the builder bundles this file next to the package copy).
"""

from __future__ import annotations

from components.contract import Component, Type, inp, out, param


class Exploding(Component):
    fmu_name = "ExplodingTest"
    fmu_description = "Test component: y = 2 u + x, x += h u; raises from t = fail_at"
    ports = (
        inp("u", "m/s", 0.0, "Input rate"),
        out("y", "m", "Feedthrough output 2 u + x", depends_on=("u",)),
        out("x", "m", "Integrated input"),
        param("fail_at", "s", 0.005, "Time from which the chosen method raises"),
        param("where", "1", "advance", "advance or outputs", type=Type.STRING,
              choices=("advance", "outputs")),
    )

    def initial_state(self, params):
        return {"x": 0.0}

    def outputs(self, t, state, inputs, params):
        if params["where"] == "outputs" and t >= params["fail_at"]:
            raise ZeroDivisionError(f"outputs exploded at t = {t}")
        return {"y": 2 * inputs["u"] + state["x"], "x": state["x"]}

    def advance(self, t, h, state, inputs, params):
        if params["where"] == "advance" and t >= params["fail_at"]:
            raise RuntimeError(f"advance exploded at t = {t}")
        return {"x": state["x"] + h * inputs["u"]}
