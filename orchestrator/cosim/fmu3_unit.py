"""Fmu3Unit: any FMI 3.0 co-simulation FMU as a :class:`Unit`, through the same checked
choke point as FMI 2's (``FmuUnit._call``: a status above fmi3Warning raises
``UnitError(unit, function, status, time, the FMU's log messages)`` and marks the
instance failed, so only ``fmi3FreeInstance`` is called on it after).

It instantiates for co-simulation with ``eventModeUsed = false`` and ``earlyReturnAllowed
= false``; FMUs that need event mode (clocks) are refused when they are read
(``fmi3_info.refusal``), and an FMU that returns early anyway fails the step. Structural
parameters are set in the Instantiated state (where FMI 3 allows it, as fmpy does), the
array sizes they give are read back, then the other parameters in initialization mode. A
step that ends with ``terminateSimulation = true`` ends the run as an FMI 2
``fmi2Terminated`` does: :class:`UnitTerminated` with ``lastSuccessfulTime``. Log messages
come through the one process-wide callback (``fmi3_api.LOG_MESSAGE``), dispatched on
``instanceEnvironment``. Values: ``fmu3_values`` (arrays, every FMI 3 type).
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from ctypes import c_bool, c_double
from typing import Any

from orchestrator.cosim.fmi3_api import (
    DISCARD,
    LIFECYCLE,
    LOG_MESSAGE,
    OPTIONAL,
    PROTOTYPES,
    status_name,
)
from orchestrator.cosim.fmi3_info import dependencies3_from, structural_parameters, variables3_from
from orchestrator.cosim.fmu3_values import Fmu3Values
from orchestrator.cosim.fmu_unit import FmuUnit
from orchestrator.cosim.units import UnitError, UnitTerminated


class Fmu3Unit(Fmu3Values, FmuUnit):
    """Drives one FMI 3.0 co-simulation FMU (a ``.fmu`` file or an unzipped folder)."""

    fmi_version = "3.0"
    _PROTOTYPES, _OPTIONAL, _LIFECYCLE = PROTOTYPES, OPTIONAL, LIFECYCLE
    _FREE, _TERMINATE, _FREE_STATE = "fmi3FreeInstance", "fmi3Terminate", "fmi3FreeFMUState"
    _STEP = "fmi3DoStep"
    _STATE_CALLS = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState",
                    "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
                    "fmi3DeserializeFMUState")
    _status_name = staticmethod(status_name)

    def __init__(self, name: str, fmu, **kwargs):
        super().__init__(name, fmu, **kwargs)
        if not self.model_description.fmiVersion.startswith("3."):
            self.close()
            raise ValueError(f"{fmu} is FMI {self.model_description.fmiVersion}, not 3.0: "
                             "use FmuUnit (or open_fmu)")
        self._structural = structural_parameters(self.model_description)
        self._hold: dict[int, Any] = {}
        # doStep's out-arguments (eventHandlingNeeded, terminateSimulation, earlyReturn;
        # lastSuccessfulTime), read after the step; the C kernel writes the same ones
        self.step_flags, self.last_time = (c_bool * 3)(), c_double(0.0)
        base = ctypes.addressof(self.step_flags)
        self._step_args = (base, base + 1, base + 2, ctypes.addressof(self.last_time))
        self._index()

    def _index(self) -> None:
        """Sizes and names per value reference, after the variables (re)read."""
        self._sizes: dict[int, int] = {}
        self._names_of: dict[int, list[str]] = {}
        for v in self.variables.values():
            self._sizes[v.vr] = self._sizes.get(v.vr, 0) + 1
            self._names_of.setdefault(v.vr, []).append(v.name)

    @property
    def needs_interpreter(self) -> bool:
        return False  # pythonfmu builds no FMI 3 FMUs

    def _instantiate(self, *args: Any):
        mark = self._log_seq
        result = self._usable("fmi3InstantiateCoSimulation")(*args)
        if not result:
            self._fail("fmi3InstantiateCoSimulation")
            raise UnitError(self.name, "fmi3InstantiateCoSimulation", "NULL", self.time,
                            self._messages_since(mark))
        return ctypes.c_void_p(result)

    def check_status(self, fname: str, status: int, mark: int) -> int:
        """As FmuUnit's; fmi3Discard from doStep with ``terminateSimulation`` set is the
        FMU ending the run (FMI 3.0, section 4.2.1)."""
        if status == DISCARD and fname == "fmi3DoStep" and self.step_flags[1]:
            self._terminated(mark)
        return super().check_status(fname, status, mark)

    def _terminated(self, mark: int) -> None:
        self._fast.pop("fmi3DoStep", None)  # only getters, terminate and free from now on
        msgs = self._messages_since(mark) if self._log_seq > mark else ""
        stop = UnitTerminated(self.name, self.time, self.last_time.value, msgs)
        self.time = self.last_time.value
        raise stop

    # --- life cycle ----------------------------------------------------------------------
    def setup(self, start_time: float, parameters: Mapping[str, Any],
              stop_time: float | None = None, tolerance: float | None = None) -> None:
        self._begin_setup(start_time)
        md = self.model_description
        resources = str((self.unzip_dir / "resources").resolve()) + "/"
        self._c = self._instantiate(self.name.encode(), md.guid.encode(), resources.encode(),
                                    False, self._logging_on, False, False, None, 0,
                                    self._log_key, ctypes.cast(LOG_MESSAGE, ctypes.c_void_p),
                                    None)
        structural = {n: v for n, v in parameters.items() if n in self._structural}
        if structural:  # in the Instantiated state, then the arrays they size
            self.set_values(structural)
            sizes = self.get_values(list(structural))
            by_vr = {self._structural[n]: int(v) for n, v in sizes.items()}
            self.variables = variables3_from(md, by_vr)
            self.dependencies = dependencies3_from(md, self.variables)
            self._index()
            self._hold.clear()
        self._call("fmi3EnterInitializationMode", tolerance is not None,
                   float(tolerance or 0.0), float(start_time), stop_time is not None,
                   float(stop_time or 0.0))
        self.set_values({n: v for n, v in parameters.items() if n not in structural})
        self._call("fmi3ExitInitializationMode")
        self._initialized = True

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        self.step_flags[1] = self.step_flags[2] = False
        mark = self._log_seq
        self._call("fmi3DoStep", t, h, True, *self._step_args)
        self.check_step_flags(mark)
        self.time = t + h

    def check_step_flags(self, mark: int) -> None:
        """After a passing fmi3DoStep (also by the C kernel, which writes the same flags):
        an early return fails the step (it was not allowed); terminateSimulation ends the
        run (UnitTerminated)."""
        if self.step_flags[2]:
            self._fail("fmi3DoStep")
            raise UnitError(self.name, "fmi3DoStep", "early return", self.time,
                            f"it returned early at t = {self.last_time.value:.6g} s though "
                            "early return was not allowed (earlyReturnAllowed = false)")
        if self.step_flags[1]:
            self._terminated(mark)
