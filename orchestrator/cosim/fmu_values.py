"""Values of an :class:`~orchestrator.cosim.fmu_unit.FmuUnit`: by flat name (any type), by
value reference (Real), and the per-tick calls of the Python executor bound once to the
row. Every call goes through the unit's checked choke point, ``_call``."""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Mapping
from ctypes import c_char_p, c_void_p
from functools import partial
from typing import Any

import numpy as np

from orchestrator.cosim.fmi2_api import Buffers
from orchestrator.cosim.units import Variable

# the FMI call suffix of the types the signal row holds as int32 (fmi2Get<suffix>)
_INT_CALLS = {"Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}


class FmuValues:
    """Mixed into FmuUnit (which has ``_call``, ``variables``, ``_bound``)."""

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set variables of any type by flat name (parameters, inputs, start values)."""
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for name, value in values.items():
            try:
                var = self.variables[name]
            except KeyError:
                raise KeyError(f"{self.name} ({self.model_name}) has no variable {name!r}") \
                    from None
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.vr)
            vals.append(value)
        for typ, (vrs, vals) in by_type.items():
            vr_arr = np.array(vrs, dtype=np.uint32)
            vp, n = c_void_p(vr_arr.ctypes.data), len(vrs)
            if typ == "Real":
                buf = np.array(vals, dtype=np.float64)
                self._call("fmi2SetReal", vp, n, c_void_p(buf.ctypes.data))
            elif typ in ("Integer", "Enumeration"):
                buf = np.array(vals, dtype=np.int32)
                self._call("fmi2SetInteger", vp, n, c_void_p(buf.ctypes.data))
            elif typ == "Boolean":
                buf = np.array([1 if v else 0 for v in vals], dtype=np.int32)
                self._call("fmi2SetBoolean", vp, n, c_void_p(buf.ctypes.data))
            elif typ == "String":
                arr = (c_char_p * n)(*[str(v).encode() for v in vals])
                self._call("fmi2SetString", vp, n, ctypes.cast(arr, c_void_p))
            else:
                raise TypeError(f"{self.name}: cannot set {typ} variables")

    def get_values(self, names: list[str]) -> dict[str, Any]:
        """Read variables of any type by flat name."""
        out: dict[str, Any] = {}
        groups: dict[str, list[Variable]] = {}
        for n in names:
            groups.setdefault(self.variables[n].type, []).append(self.variables[n])
        for typ, vars_ in groups.items():
            vr_arr = np.array([v.vr for v in vars_], dtype=np.uint32)
            vp, n = c_void_p(vr_arr.ctypes.data), len(vars_)
            if typ == "Real":
                buf = np.zeros(n)
                self._call("fmi2GetReal", vp, n, c_void_p(buf.ctypes.data))
                vals = buf.tolist()
            elif typ in ("Integer", "Enumeration", "Boolean"):
                buf = np.zeros(n, dtype=np.int32)
                fname = "fmi2GetBoolean" if typ == "Boolean" else "fmi2GetInteger"
                self._call(fname, vp, n, c_void_p(buf.ctypes.data))
                vals = [bool(x) for x in buf] if typ == "Boolean" else buf.tolist()
            elif typ == "String":
                arr = (c_char_p * n)()
                self._call("fmi2GetString", vp, n, ctypes.cast(arr, c_void_p))
                vals = [(s or b"").decode() for s in arr]
            else:
                raise TypeError(f"{self.name}: cannot get {typ} variables")
            out.update({v.name: x for v, x in zip(vars_, vals, strict=True)})
        return {n: out[n] for n in names}

    # --- values by value reference ------------------------------------------------------
    def get_real(self, vrs: np.ndarray) -> np.ndarray:
        b = Buffers(vrs)
        self._call("fmi2GetReal", b.vr_ptr, b.n, b.val_ptr)
        return b.values

    def set_real(self, vrs: np.ndarray, values: np.ndarray) -> None:
        b = Buffers(vrs)
        b.values[:] = values
        self._call("fmi2SetReal", b.vr_ptr, b.n, b.val_ptr)

    # the per-tick calls of the Python executor, bound once to the row (the C kernel
    # calls the same functions through their pointers)
    def bind_get_real(self, vrs: np.ndarray, out: np.ndarray) -> Callable[[], Any]:
        b = self._bound_buffers(vrs, out)
        # the plain function with self bound by the partial: no bound-method hop per call
        return partial(type(self)._call, self, "fmi2GetReal", b.vr_ptr, b.n,
                       c_void_p(out.ctypes.data))

    def bind_set_real(self, vrs: np.ndarray, src: np.ndarray) -> Callable[[], Any]:
        b = self._bound_buffers(vrs, src)
        return partial(type(self)._call, self, "fmi2SetReal", b.vr_ptr, b.n,
                       c_void_p(src.ctypes.data))

    def bind_get(self, type_, vrs, out, names):
        if type_ not in _INT_CALLS:
            return super().bind_get(type_, vrs, out, names)
        b = self._bound_buffers(vrs, out)
        ints = np.zeros(len(vrs), dtype=np.int32)  # fmi2Integer and fmi2Boolean are int
        self._bound.append((b, ints))
        call = partial(self._call, "fmi2Get" + _INT_CALLS[type_], b.vr_ptr, b.n,
                       c_void_p(ints.ctypes.data))

        def get() -> None:
            call()
            out[:] = ints
        return get

    def bind_set(self, type_, vrs, src, names):
        if type_ not in _INT_CALLS:
            return super().bind_set(type_, vrs, src, names)
        b = self._bound_buffers(vrs, src)
        ints = np.zeros(len(vrs), dtype=np.int32)
        self._bound.append((b, ints))
        call = partial(self._call, "fmi2Set" + _INT_CALLS[type_], b.vr_ptr, b.n,
                       c_void_p(ints.ctypes.data))
        boolean = type_ == "Boolean"

        def set_() -> None:
            ints[:] = src != 0 if boolean else src
            call()
        return set_

    def _bound_buffers(self, vrs: np.ndarray, values: np.ndarray) -> Buffers:
        if values.dtype != np.float64 or not values.flags.c_contiguous \
                or values.size != len(vrs):
            raise ValueError(f"{self.name}: a bound call needs a contiguous float64 array "
                             f"of {len(vrs)} values")
        b = Buffers(np.asarray(vrs, dtype=np.uint32))
        self._bound.append((b, values))  # the C side keeps raw pointers into both
        return b

