"""FMU state save and restore for :class:`~orchestrator.cosim.fmu_unit.FmuUnit`: live
``fmi2FMUstate`` handles (freed when collected or at close) and their serialised bytes.
Every call goes through the unit's checked choke point, ``_call``."""

from __future__ import annotations

import ctypes
import weakref
from ctypes import c_size_t

from fmpy.fmi2 import fmi2FMUstate

from orchestrator.cosim.units import UnitError


class FmuState:
    """An ``fmi2FMUstate`` of one FmuUnit instance; freed when collected or at close."""

    __slots__ = ("pointer", "_unit", "__weakref__")

    def __init__(self, unit: FmuStates, pointer: fmi2FMUstate):
        self.pointer = pointer
        self._unit = weakref.ref(unit)

    def __del__(self):
        unit = self._unit()
        if unit is not None:
            unit._release_state(self)



class FmuStates:
    """The state half of FmuUnit (it provides ``_call``, ``_c``, ``_live_states``,
    ``can_get_state`` and the failure flags). ``_STATE_CALLS``: the FMI functions, in
    the order get, set, free, size, serialize, deserialize (FMI 3 spells them
    ``fmi3GetFMUState``..)."""

    _STATE_CALLS = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
                    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
                    "fmi2DeSerializeFMUstate")

    def get_state(self) -> FmuState:
        if not self.can_get_state:
            raise UnitError(self.name, self._STATE_CALLS[0], "unsupported", self.time,
                            "the FMU has canGetAndSetFMUstate = false")
        ptr = fmi2FMUstate()
        self._call(self._STATE_CALLS[0], ctypes.addressof(ptr))
        state = FmuState(self, ptr)
        self._live_states[id(state)] = ptr
        return state

    def set_state(self, state: FmuState | bytes) -> None:
        if isinstance(state, bytes | bytearray):
            state = self.deserialize_state(bytes(state))
        self._call(self._STATE_CALLS[1], state.pointer)

    def serialize_state(self, state: FmuState) -> bytes:
        size = c_size_t()
        self._call(self._STATE_CALLS[3], state.pointer, ctypes.addressof(size))
        buf = ctypes.create_string_buffer(size.value)
        self._call(self._STATE_CALLS[4], state.pointer, ctypes.addressof(buf), size.value)
        return buf.raw

    def deserialize_state(self, data: bytes) -> FmuState:
        buf = ctypes.create_string_buffer(data, len(data))
        ptr = fmi2FMUstate()
        self._call(self._STATE_CALLS[5], ctypes.addressof(buf), len(data),
                   ctypes.addressof(ptr))
        state = FmuState(self, ptr)
        self._live_states[id(state)] = ptr
        return state

    def _release_state(self, state: FmuState) -> None:
        ptr = self._live_states.pop(id(state), None)
        if ptr is not None and self._c is not None and not self._closed and not self._failed:
            try:
                self._call(self._STATE_CALLS[2], ctypes.addressof(ptr))
            except UnitError:
                pass
