"""Values of an :class:`~orchestrator.cosim.fmu3_unit.Fmu3Unit`: FMI 3 calls on whole
arrays, assembled from the flat element names the master uses (``fmi3_info``).

A call names value references and passes ``nValues`` values: every element of each array
it names. :func:`Layout` maps flat names to that: the distinct value references in order,
the number of values, and where each flat name's value sits. A get reads whole arrays and
picks; a set of only some elements of an array fills the others from the values last set
(``_hold``, one per array variable and shared by every call of the unit, so two calls that
set different elements of one array do not undo each other). Every call goes through the
unit's checked choke point, ``_call``.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Mapping, Sequence
from ctypes import c_char_p, c_size_t, c_void_p
from typing import Any

import numpy as np

from orchestrator.cosim.fmi_types import DTYPES, EXACT_LIMIT, FMI3_CALL
from orchestrator.cosim.units import UnitError, Variable


class Layout:
    """The FMI 3 call for flat ``names`` of one type: ``vrs`` (distinct, in order),
    ``n_values``, ``positions`` (per name, its place among the values), ``complete``
    (the names are every element of those arrays, in order: values pass as they are)."""

    __slots__ = ("suffix", "vrs", "vr_ptr", "nvr", "n_values", "positions", "complete",
                 "offsets")

    def __init__(self, variables: Mapping[str, Variable], sizes: Mapping[int, int],
                 names: Sequence[str]):
        first = variables[names[0]]
        self.suffix = FMI3_CALL[first.type]
        order: dict[int, int] = {}  # vr -> offset among the values
        n = 0
        for name in names:
            vr = variables[name].vr
            if vr not in order:
                order[vr] = n
                n += sizes[vr]
        self.offsets = order
        self.vrs = np.array(list(order), dtype=np.uint32)
        self.vr_ptr, self.nvr, self.n_values = c_void_p(self.vrs.ctypes.data), len(order), n
        self.positions = np.array([order[variables[m].vr] + variables[m].index for m in names],
                                  dtype=np.intp)
        self.complete = np.array_equal(self.positions, np.arange(n))


class Fmu3Values:
    """Mixed into Fmu3Unit (it has ``_call``, ``variables``, ``_sizes``, ``_bound``)."""

    def _layout(self, names: Sequence[str]) -> Layout:
        return Layout(self.variables, self._sizes, names)

    def _held(self, vr: int, suffix: str) -> np.ndarray:
        """The values last set of array ``vr`` (its start values before any set)."""
        held = self._hold.get(vr)
        if held is None:
            starts = [v.start for v in self.variables.values() if v.vr == vr]
            if suffix in DTYPES:
                held = np.array([0 if s is None else s for s in starts], dtype=DTYPES[suffix])
            else:
                held = np.array([("" if suffix == "String" else b"") if s is None else s
                                 for s in starts], dtype=object)
            self._hold[vr] = held
        return held

    def _gather(self, lay: Layout, names: Sequence[str], values: Sequence[Any]) -> np.ndarray:
        """The ``n_values`` values of a set: ``values`` of ``names``, the rest held."""
        if lay.complete:
            dtype = DTYPES.get(lay.suffix, object)
            buf = np.array(list(values), dtype=dtype) if dtype is not object else \
                np.array(list(values), dtype=object)
        else:
            buf = np.concatenate([self._held(int(vr), lay.suffix) for vr in lay.vrs])
            buf[lay.positions] = list(values)
        for vr, off in lay.offsets.items():  # what the array holds from now on
            if self._sizes[vr] > 1 or vr in self._hold:
                self._hold[vr] = buf[off:off + self._sizes[vr]].copy()
        return buf

    def _call_values(self, get: bool, lay: Layout, buf: np.ndarray) -> None:
        fname = ("fmi3Get" if get else "fmi3Set") + lay.suffix
        if lay.suffix == "String":
            if get:
                arr = (c_char_p * lay.n_values)()
                self._call(fname, lay.vr_ptr, lay.nvr, ctypes.cast(arr, c_void_p), lay.n_values)
                buf[:] = [(s or b"").decode() for s in arr]
            else:
                arr = (c_char_p * lay.n_values)(*[str(v).encode() for v in buf])
                self._call(fname, lay.vr_ptr, lay.nvr, ctypes.cast(arr, c_void_p), lay.n_values)
        elif lay.suffix == "Binary":
            sizes = (c_size_t * lay.n_values)()
            ptrs = (c_void_p * lay.n_values)()
            if get:
                self._call(fname, lay.vr_ptr, lay.nvr, ctypes.addressof(sizes),
                           ctypes.addressof(ptrs), lay.n_values)
                buf[:] = [ctypes.string_at(p, s) if p else b"" for p, s in zip(ptrs, sizes,
                                                                               strict=True)]
            else:
                keep = [ctypes.create_string_buffer(bytes(v), len(v)) for v in buf]
                for k, b in enumerate(keep):
                    sizes[k], ptrs[k] = len(buf[k]), ctypes.addressof(b)
                self._call(fname, lay.vr_ptr, lay.nvr, ctypes.addressof(sizes),
                           ctypes.addressof(ptrs), lay.n_values)
        else:
            self._call(fname, lay.vr_ptr, lay.nvr, c_void_p(buf.ctypes.data), lay.n_values)

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set variables of any type by flat name (parameters, inputs, start values)."""
        by_type: dict[str, list[str]] = {}
        for name in values:
            if name not in self.variables:
                raise KeyError(f"{self.name} ({self.model_name}) has no variable {name!r}")
            by_type.setdefault(self.variables[name].type, []).append(name)
        for names in by_type.values():
            lay = self._layout(names)
            vals = [values[n] for n in names]
            if lay.suffix == "Boolean":
                vals = [bool(v) for v in vals]
            elif lay.suffix == "Binary":  # bytes, or hex text as a scenario gives it
                vals = [bytes.fromhex(v) if isinstance(v, str) else bytes(v) for v in vals]
            self._call_values(False, lay, self._gather(lay, names, vals))

    def get_values(self, names: list[str]) -> dict[str, Any]:
        """Read variables of any type by flat name (Int64 and UInt64 exactly)."""
        out: dict[str, Any] = {}
        by_type: dict[str, list[str]] = {}
        for n in names:
            by_type.setdefault(self.variables[n].type, []).append(n)
        for group in by_type.values():
            lay = self._layout(group)
            buf = np.zeros(lay.n_values, dtype=DTYPES.get(lay.suffix, object))
            self._call_values(True, lay, buf)
            picked = buf[lay.positions].tolist()
            out.update(zip(group, picked, strict=True))
        return {n: out[n] for n in names}

    def _whole(self, vrs: np.ndarray) -> Layout:
        """The Float64 layout of ``vrs`` as ``unit.vrs(names)`` gives them: each array's
        value reference once per element, so the elements of whole arrays, in order."""
        names = [m for vr in dict.fromkeys(np.asarray(vrs).tolist())
                 for m in self._names_of[vr]]
        lay = self._layout(names)
        if lay.n_values != len(vrs) or lay.suffix != "Float64":
            raise ValueError(f"{self.name}: get_real/set_real take whole Float64 arrays of "
                             "an FMI 3 FMU; use get_values/set_values by name")
        return lay

    def get_real(self, vrs: np.ndarray) -> np.ndarray:
        lay = self._whole(vrs)
        buf = np.zeros(lay.n_values)
        self._call_values(True, lay, buf)
        return buf

    def set_real(self, vrs: np.ndarray, values: np.ndarray) -> None:
        lay = self._whole(vrs)
        self._call_values(False, lay, np.ascontiguousarray(values, dtype=np.float64))

    def inexact(self, fname: str, names: Sequence[str]) -> UnitError:
        """The error of an Int64/UInt64 value the float64 row cannot hold exactly."""
        self._fail(fname)
        return UnitError(self.name, fname, "not exact", self.time,
                         f"a {fname[7:]} value beyond 2**53 cannot travel exactly in the "
                         f"float64 signal row ({', '.join(names)})")

    # --- the per-tick calls of the Python executor, bound once to the row --------------
    def bind_get(self, type_: str, vrs, out: np.ndarray, names: Sequence[str]
                 ) -> Callable[[], Any]:
        """Read ``names`` (one numeric type) into ``out`` (float64, as the row holds it)."""
        lay = self._layout(list(names))
        self._bound.append((lay, out))
        fname = "fmi3Get" + lay.suffix
        call = self._call
        if lay.suffix == "Float64" and lay.complete:  # straight into the row
            args = (lay.vr_ptr, lay.nvr, c_void_p(out.ctypes.data), lay.n_values)
            return lambda: call(fname, *args)
        buf = np.zeros(lay.n_values, dtype=DTYPES[lay.suffix])
        self._bound.append((buf,))
        args = (lay.vr_ptr, lay.nvr, c_void_p(buf.ctypes.data), lay.n_values)
        pos = None if lay.complete else lay.positions
        wide = lay.suffix in ("Int64", "UInt64")

        def get() -> None:
            call(fname, *args)
            if wide and (buf > EXACT_LIMIT).any() or lay.suffix == "Int64" and \
                    (buf < -EXACT_LIMIT).any():
                raise self.inexact(fname, names)
            out[:] = buf if pos is None else buf[pos]
        return get

    def bind_set(self, type_: str, vrs, src: np.ndarray, names: Sequence[str]
                 ) -> Callable[[], Any]:
        """Set ``names`` (one numeric type) from ``src`` (float64 row values: whole numbers
        for the integer types, nonzero is true)."""
        lay = self._layout(list(names))
        self._bound.append((lay, src))
        fname = "fmi3Set" + lay.suffix
        call = self._call
        if lay.suffix == "Float64" and lay.complete:
            args = (lay.vr_ptr, lay.nvr, c_void_p(src.ctypes.data), lay.n_values)
            return lambda: call(fname, *args)
        if lay.complete:
            buf = np.zeros(lay.n_values, dtype=DTYPES[lay.suffix])
            self._bound.append((buf,))
            args = (lay.vr_ptr, lay.nvr, c_void_p(buf.ctypes.data), lay.n_values)
            boolean = lay.suffix == "Boolean"

            def set_() -> None:
                buf[:] = src != 0 if boolean else src
                call(fname, *args)
            return set_
        names = list(names)

        def set_partial() -> None:  # some elements of an array: the rest as last set
            self._call_values(False, lay, self._gather(lay, names, src.tolist()))
        return set_partial
