"""Tests only: a native model that asks to end the simulation (``m->terminate``, model.h),
built as FMI 2.0 and 3.0 to check how each plumbing reports it. Its C file is
``Stopper.c`` beside this module."""

from __future__ import annotations

from components.contract import Component, out, param


class Stopper(Component):
    """Counts steps and asks to end the simulation once ``stop_time`` is reached."""

    fmu_name = "Stopper"
    ports = (param("stop_time", "s", 0.005, "when the model ends the simulation"),
             out("t", "s", "the communication point"))

    def outputs(self, t, state, inputs, params):
        return {"t": t}
