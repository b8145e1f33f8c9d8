"""The FMI 3.0 C API as Fmu3Unit calls it: ctypes prototypes on raw pointers and the one
process-wide log callback (dispatching on ``instanceEnvironment``, as FMI 2's does on
``componentEnvironment``). No status checks here: that is Fmu3Unit's choke point."""

from __future__ import annotations

from ctypes import c_bool, c_char_p, c_double, c_int, c_size_t, c_void_p
from typing import Any

from fmpy.fmi3 import fmi3LogMessageCallback

from orchestrator.cosim.fmi2_api import UNITS

FMI3_STATUS = ("fmi3OK", "fmi3Warning", "fmi3Discard", "fmi3Error", "fmi3Fatal")
WARNING, DISCARD = 1, 2

_P = c_void_p
_VALUES = (c_int, (_P, _P, c_size_t, _P, c_size_t))  # (inst, vrs, nvr, values, nValues)
_TYPES = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
          "Int64", "UInt64", "Boolean", "String")
PROTOTYPES: dict[str, tuple[Any, tuple]] = {
    "fmi3InstantiateCoSimulation": (c_void_p, (c_char_p, c_char_p, c_char_p, c_bool, c_bool,
                                               c_bool, c_bool, _P, c_size_t, _P, _P, _P)),
    "fmi3FreeInstance": (None, (_P,)),
    "fmi3EnterConfigurationMode": (c_int, (_P,)),
    "fmi3ExitConfigurationMode": (c_int, (_P,)),
    "fmi3EnterInitializationMode": (c_int, (_P, c_bool, c_double, c_double, c_bool, c_double)),
    "fmi3ExitInitializationMode": (c_int, (_P,)),
    "fmi3Terminate": (c_int, (_P,)),
    "fmi3DoStep": (c_int, (_P, c_double, c_double, c_bool, _P, _P, _P, _P)),
    **{f"fmi3Get{t}": _VALUES for t in _TYPES},
    **{f"fmi3Set{t}": _VALUES for t in _TYPES},
    # (inst, vrs, nvr, sizes, values, nValues)
    "fmi3GetBinary": (c_int, (_P, _P, c_size_t, _P, _P, c_size_t)),
    "fmi3SetBinary": (c_int, (_P, _P, c_size_t, _P, _P, c_size_t)),
    "fmi3GetFMUState": (c_int, (_P, _P)),
    "fmi3SetFMUState": (c_int, (_P, _P)),
    "fmi3FreeFMUState": (c_int, (_P, _P)),
    "fmi3SerializedFMUStateSize": (c_int, (_P, _P, _P)),
    "fmi3SerializeFMUState": (c_int, (_P, _P, _P, c_size_t)),
    "fmi3DeserializeFMUState": (c_int, (_P, _P, c_size_t, _P)),
}
LIFECYCLE = frozenset({"fmi3InstantiateCoSimulation", "fmi3FreeInstance"})
# every getter and setter is optional: an FMU without variables of a type need not
# export its functions (a call to a missing one is refused by name)
OPTIONAL = frozenset({f for f in PROTOTYPES if f.startswith(("fmi3Get", "fmi3Set"))}
                     | {"fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode",
                        "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState",
                        "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
                        "fmi3DeserializeFMUState"})


def status_name(status: int) -> str | None:
    """``fmi3OK``..``fmi3Fatal``; None outside the standard."""
    return FMI3_STATUS[status] if 0 <= status < len(FMI3_STATUS) else None


def _dispatch_log(env, status, category, message) -> None:
    ref = UNITS.get(env or 0)
    unit = ref() if ref is not None else None
    if unit is not None:
        unit._on_log(status, category, message)


LOG_MESSAGE = fmi3LogMessageCallback(_dispatch_log)  # lives as long as the process
