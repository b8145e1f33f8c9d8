"""The FMI 2.0 C API as FmuUnit calls it: ctypes prototypes on raw pointers, the one
process-wide logger callback (dispatching on ``componentEnvironment``) and the cached
value-reference buffers of the fast path. No status checks here: that is FmuUnit's choke
point."""

from __future__ import annotations

import ctypes
import itertools
import weakref
from ctypes import c_char_p, c_double, c_int, c_size_t, c_void_p
from typing import Any

import numpy as np
from fmpy.fmi2 import calloc as _calloc
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackLoggerTYPE,
    fmi2ValueReference,
)
from fmpy.fmi2 import free as _free

WARNING = 1  # the last passing status, fmi2Warning
DISCARD = 2  # fmi2Discard: from fmi2DoStep, the step ended early (maybe by request)
# fmi2StatusKind values of the status queries
LAST_SUCCESSFUL_TIME, TERMINATED = 2, 3

_P = c_void_p
# (restype, argtypes) of the functions we call; pointers are passed raw (c_void_p)
PROTOTYPES: dict[str, tuple[Any, tuple]] = {
    "fmi2Instantiate": (c_void_p, (c_char_p, c_int, c_char_p, c_char_p, _P, c_int, c_int)),
    "fmi2FreeInstance": (None, (_P,)),
    "fmi2SetupExperiment": (c_int, (_P, c_int, c_double, c_double, c_int, c_double)),
    "fmi2EnterInitializationMode": (c_int, (_P,)),
    "fmi2ExitInitializationMode": (c_int, (_P,)),
    "fmi2Terminate": (c_int, (_P,)),
    "fmi2DoStep": (c_int, (_P, c_double, c_double, c_int)),
    "fmi2GetReal": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2SetReal": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2GetInteger": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2SetInteger": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2GetBoolean": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2SetBoolean": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2GetString": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2SetString": (c_int, (_P, _P, c_size_t, _P)),
    "fmi2GetRealStatus": (c_int, (_P, c_int, _P)),
    "fmi2GetBooleanStatus": (c_int, (_P, c_int, _P)),
    "fmi2GetFMUstate": (c_int, (_P, _P)),
    "fmi2SetFMUstate": (c_int, (_P, _P)),
    "fmi2FreeFMUstate": (c_int, (_P, _P)),
    "fmi2SerializedFMUstateSize": (c_int, (_P, _P, _P)),
    "fmi2SerializeFMUstate": (c_int, (_P, _P, _P, c_size_t)),
    "fmi2DeSerializeFMUstate": (c_int, (_P, _P, c_size_t, _P)),
}
LIFECYCLE = frozenset({"fmi2Instantiate", "fmi2FreeInstance"})  # no status / no instance
# Every function above not in OPTIONAL must be exported, else the FMU is refused (exit 2)
# naming it. FMI 2.0 requires fmi2CancelStep too, but the master never calls it (no step
# is asynchronous), so an FMU without it runs: refusing it would protect nothing.
OPTIONAL = {"fmi2GetRealStatus", "fmi2GetBooleanStatus",  # without them: no termination
            "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
            "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"}


UNITS: dict[int, weakref.ref] = {}  # componentEnvironment key -> FmuUnit
KEYS = itertools.count(1)


def _dispatch_log(env, instance, status, category, message) -> None:
    ref = UNITS.get(env or 0)
    unit = ref() if ref is not None else None
    if unit is not None:
        unit._on_log(status, category, message)


LOGGER = fmi2CallbackLoggerTYPE(_dispatch_log)  # these live as long as the process
ALLOCATE = fmi2CallbackAllocateMemoryTYPE(_calloc)
FREE = fmi2CallbackFreeMemoryTYPE(_free)


class Buffers:
    """Converted value references and a value buffer, for one vr array."""

    __slots__ = ("vrs", "vr_ptr", "n", "values", "val_ptr")

    def __init__(self, vrs: np.ndarray):
        self.vrs = np.ascontiguousarray(vrs, dtype=np.uint32)  # fmi2ValueReference
        assert ctypes.sizeof(fmi2ValueReference) == 4
        self.n = c_size_t(self.vrs.size)
        self.vr_ptr = c_void_p(self.vrs.ctypes.data)
        self.values = np.zeros(self.vrs.size)
        self.val_ptr = c_void_p(self.values.ctypes.data)


