"""The C kernel: the plan run for a block of ticks in C (``kernel.c``), loaded with ctypes.

It is compiled like the native FMUs (``components.fmu.native.build.compiler``: the system
``cc``, else ``python -m ziglang cc``) and kept in the user cache keyed by the hash of its
source, flags and compiler (``$XDG_CACHE_HOME/znn-cosim/kernel/<sha256>/kernel.so``,
written to a temporary name and renamed). :func:`executor_for` gives a
:class:`KernelExecutor` when the kernel can drive every unit of the plan, else the plain
:class:`~orchestrator.cosim.executor.PythonExecutor` with the reason: in-process units,
pythonfmu FMUs (their slaves need the interpreter), String calls, a set of part of an FMI 3
array, no compiler. FMI 3 units are driven with their typed calls on whole arrays
(``_fmi3_ops``); a step that asks to terminate or returns early ends the block and is
reported by the unit (``Fmu3Unit.check_step_flags``), as an Int64 the row cannot hold is.

The kernel calls the units' FMI functions directly; when a call fails (a status above
fmi2Warning) or a screen finds a non-finite value it returns, and the failure goes through
the same Python code as the Python executor's: ``FmuUnit.check_status`` (the choke point:
unit, function, status, time, the FMU's messages since that call) or
``executor.raise_non_finite``. Single ticks (``evaluate``, ``step``) go through the Python
executor on the same row.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from ctypes import POINTER, Structure, c_double, c_int32, c_int64, c_void_p
from pathlib import Path

import numpy as np

from orchestrator.cosim.executor import PythonExecutor, raise_non_finite
from orchestrator.cosim.fmi_types import DTYPES
from orchestrator.cosim.plan import Call, Plan, Screen
from orchestrator.cosim.units import Unit

SOURCE = Path(__file__).with_name("kernel.c")
FLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=default", "-ffp-contract=off")
# as in kernel.c
KINDS = {"fmi2GetReal": 0, "fmi2GetInteger": 1, "fmi2GetBoolean": 2, "fmi2SetReal": 3,
         "fmi2SetInteger": 4, "fmi2SetBoolean": 5}
SCREEN = 6
FUNCTIONS = ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger",
             "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean")
# an FMI 3 unit's timing slots: every get counts as fmi3GetFloat64, every set likewise
FUNCTIONS3 = ("fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32",
              "fmi3SetInt32", "fmi3GetBoolean", "fmi3SetBoolean")
GET3, SET3 = 7, 8
ELEMS = {t: i for i, t in enumerate(("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16",
                                     "Int32", "UInt32", "Int64", "UInt64", "Boolean"))}
DONE, FAILED_STATUS, NON_FINITE, STEP_FLAGS, INEXACT = 0, 1, 2, 3, 4
IN_DELAYED, IN_SEQUENCE, IN_STEP = 0, 1, 2


class _Op(Structure):
    _fields_ = [("kind", c_int32), ("unit", c_int32), ("n", c_int32), ("first", c_int32),
                ("elem", c_int32), ("nvr", c_int32), ("vr3", c_int32), ("n_values", c_int32),
                ("buf", c_int64), ("fn", c_void_p)]


class _Unit(Structure):
    _fields_ = [("component", c_void_p), ("fn", c_void_p * len(FUNCTIONS)),
                ("log_seq", c_void_p), ("fmi3", c_int32), ("flags3", c_void_p),
                ("last3", c_void_p)]


class _Plan(Structure):
    _fields_ = [("n_signals", c_int32), ("n_ops", c_int32), ("n_delayed", c_int32),
                ("n_steps", c_int32), ("units", c_void_p), ("ops", c_void_p),
                ("delayed", c_void_p), ("vrs", c_void_p), ("slots", c_void_p),
                ("steps", c_void_p), ("vr3", c_void_p), ("pos", c_void_p),
                ("hold", c_void_p), ("cur", c_void_p), ("scratch", c_void_p),
                ("ints", c_void_p), ("ns", c_void_p)]


class _Outcome(Structure):
    _fields_ = [("result", c_int32), ("phase", c_int32), ("index", c_int32),
                ("status", c_int32), ("mark", c_int64), ("ticks_recorded", c_int64),
                ("ticks_stepped", c_int64)]


class KernelUnavailable(RuntimeError):
    """No compiler, or the kernel does not build or load."""


_LIB: ctypes.CDLL | None = None


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "znn-cosim" / "kernel"


def _private(path: Path) -> bool:
    """Owned by this user and writable by no one else."""
    st = path.lstat()
    return st.st_uid == os.getuid() and not st.st_mode & 0o022 and not path.is_symlink()


def library() -> ctypes.CDLL:
    """The built kernel, compiled on first use and cached by source hash."""
    global _LIB
    if _LIB is not None:
        return _LIB
    from components.fmu.native.build import BuildError, compiler, host_platform

    try:
        cc = compiler(host_platform())
    except BuildError as exc:
        raise KernelUnavailable(str(exc)) from exc
    source = SOURCE.read_bytes()
    digest = hashlib.sha256(b"\0".join([source, " ".join(FLAGS).encode(),
                                        " ".join(cc).encode()])).hexdigest()
    folder = cache_dir() / digest
    path = folder / "kernel.so"
    throwaway = path.is_file() and not (_private(folder) and _private(path))
    if throwaway:  # not ours alone: build anew, in a folder removed once the library loads
        folder = Path(tempfile.mkdtemp(prefix="znn_kernel_"))
        path = folder / "kernel.so"
    if not path.is_file():
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        fd, tmp = tempfile.mkstemp(prefix=".kernel.", suffix=".so", dir=folder)
        os.close(fd)
        try:
            proc = subprocess.run([*cc, *FLAGS, str(SOURCE), "-o", tmp, "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise KernelUnavailable(f"the kernel did not compile:\n{proc.stderr}")
            os.replace(tmp, path)  # atomic: parallel runs may build it at once
        except OSError as exc:
            raise KernelUnavailable(f"cannot build the kernel: {exc}") from exc
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise KernelUnavailable(f"cannot load {path}: {exc}") from exc
    finally:
        if throwaway:  # a loaded library stays mapped after its file is gone
            shutil.rmtree(folder, ignore_errors=True)
    lib.znn_run_block.restype = c_int32
    lib.znn_run_block.argtypes = [POINTER(_Plan), c_int64, c_int64, c_void_p, c_void_p,
                                  c_double, c_double, c_void_p, c_void_p, c_int64,
                                  POINTER(_Outcome)]
    _LIB = lib
    return lib


def why_not(plan: Plan, units: Sequence[Unit]) -> str | None:
    """Why the kernel cannot drive this plan, or None when it can."""
    from orchestrator.cosim.fmu_unit import FmuUnit

    by_name = {u.name: u for u in units}
    for u in units:
        if not isinstance(u, FmuUnit):
            return f"{u.name} is not an FMU"
        if u.needs_interpreter:
            return f"{u.name} is a pythonfmu FMU (its slave runs in the interpreter)"
        if _is_fmi3(u):
            needed = {"fmi3DoStep"} | {c.fmi for c in (*plan.calls, *plan.delayed)
                                       if c.unit == u.name}
        else:
            needed = set(FUNCTIONS)
        missing = sorted(f for f in needed if f not in u._fn)
        if missing:
            return f"{u.name} lacks {', '.join(missing)}"
    for c in (*plan.calls, *plan.delayed):
        u = by_name[c.unit]
        if _is_fmi3(u) and not c.is_get and not u._layout(c.names).complete:
            return (f"{c.unit} sets part of an FMI 3 array ({', '.join(c.names[:3])}..); the "
                    "other elements keep their last values in the Python executor")
    if any(not c.in_row for c in (*plan.calls, *plan.delayed)):
        return "the plan has String or Binary calls"
    try:
        library()
    except KernelUnavailable as exc:
        return str(exc).splitlines()[0]
    return None


def _is_fmi3(u) -> bool:
    return getattr(u, "fmi_version", "2.0").startswith("3")


def executor_for(plan: Plan, units: Sequence[Unit], kind: str = "auto"):
    """(executor, reason): the kernel where it can drive the plan (``kind`` "auto" or
    "kernel"), else the Python executor and why (``kind`` "python": asked for)."""
    python = PythonExecutor(plan, units)
    if kind == "python":
        return python, "asked for"
    reason = why_not(plan, units)
    if reason is None:
        return KernelExecutor(python, units), None
    if kind == "kernel":
        raise KernelUnavailable(reason)
    return python, reason


class KernelExecutor:
    """Runs blocks of ticks in C; single ticks and failures through the Python executor."""

    name = "c-kernel"

    def __init__(self, python: PythonExecutor, units: Sequence[Unit]):
        self.python, self.plan = python, python.plan
        self.cur, self.strings = python.cur, python.strings
        self.string_changes = python.string_changes  # none: the kernel runs no String calls
        self._out = _Outcome()
        self._timed: tuple | None = None  # the timed ticks of the run, as arrays
        self._lib = library()
        plan = self.plan
        self.units = list(units)
        index = {u.name: i for i, u in enumerate(self.units)}
        calls = [c for c in plan.sequence if isinstance(c, Call)] + plan.delayed
        self._vrs = np.concatenate([c.vrs for c in calls] or [np.zeros(0)]).astype(np.uint32)
        self._slots = np.concatenate([c.slots for c in calls] or [np.zeros(0)]).astype(
            np.int64)
        first = dict(zip(map(id, calls), np.cumsum([0] + [len(c.vrs) for c in calls]).tolist(),
                         strict=False))
        self._fmi3_ops(calls)

        def ops(seq) -> ctypes.Array:
            arr = (_Op * max(len(seq), 1))()
            for k, c in enumerate(seq):
                if isinstance(c, Screen):
                    arr[k] = _Op(SCREEN, 0, 0, 0)
                elif id(c) in self._op3:
                    arr[k] = _Op(GET3 if c.is_get else SET3, index[c.unit], len(c.vrs),
                                 first[id(c)], *self._op3[id(c)])
                else:
                    arr[k] = _Op(KINDS[c.fmi], index[c.unit], len(c.vrs), first[id(c)])
            return arr

        self._ops, self._delayed = ops(plan.sequence), ops(plan.delayed)
        self._units = (_Unit * len(self.units))()
        for k, u in enumerate(self.units):
            if _is_fmi3(u):  # its gets and sets are in the ops; fn[0] is fmi3DoStep
                fns = [ctypes.cast(u._fn["fmi3DoStep"], c_void_p).value] + [None] * 6
                self._units[k] = _Unit(u._c.value, (c_void_p * len(FUNCTIONS))(*fns),
                                       ctypes.addressof(u.log_count), 1,
                                       ctypes.addressof(u.step_flags),
                                       ctypes.addressof(u.last_time))
                continue
            fns = [ctypes.cast(u._fn[f], c_void_p).value for f in FUNCTIONS]
            self._units[k] = _Unit(u._c.value, (c_void_p * len(FUNCTIONS))(*fns),
                                   ctypes.addressof(u.log_count))
        self._steps = np.array([index[n] for n in plan.steps], dtype=np.int32)
        width = max([len(c.vrs) for c in calls] + [1])
        self._scratch, self._ints = np.zeros(width), np.zeros(width, dtype=np.int32)
        self._ns = np.zeros((len(self.units), len(FUNCTIONS)), dtype=np.int64)
        p = _Plan()
        p.n_signals, p.n_ops = len(plan.signals), len(plan.sequence)
        p.n_delayed, p.n_steps = len(plan.delayed), len(self._steps)
        p.units, p.ops = ctypes.addressof(self._units), ctypes.addressof(self._ops)
        p.delayed = ctypes.addressof(self._delayed)
        for name, arr in (("vrs", self._vrs), ("slots", self._slots), ("steps", self._steps),
                          ("vr3", self._vr3), ("pos", self._pos), ("hold", self._hold),
                          ("cur", self.cur), ("scratch", self._scratch), ("ints", self._ints),
                          ("ns", self._ns)):
            setattr(p, name, arr.ctypes.data)
        self._plan = p

    def _fmi3_ops(self, calls) -> None:
        """The FMI 3 calls' fields: value type, distinct value references (into ``_vr3``),
        values (a region of ``_hold``, a set's filled with the values last set), function,
        and each slot's position among the values (``_pos``, beside ``_slots``)."""
        units = {u.name: u for u in self.units}
        self._op3: dict[int, tuple] = {}
        vr3, pos, regions, size = [], [], [], 0
        for c in calls:
            u = units[c.unit]
            if not _is_fmi3(u):
                pos.append(np.zeros(len(c.vrs), dtype=np.int64))
                continue
            lay = u._layout(c.names)
            dtype = np.dtype(DTYPES[lay.suffix])
            init = np.zeros(lay.n_values, dtype=dtype)
            if not c.is_get:
                init[:] = np.concatenate([u._held(int(v), lay.suffix) for v in lay.vrs])
            regions.append((size, init))
            self._op3[id(c)] = (ELEMS[lay.suffix], lay.nvr, len(vr3), lay.n_values, size,
                                ctypes.cast(u._fn[c.fmi], c_void_p).value)
            vr3 += lay.vrs.tolist()
            pos.append(lay.positions.astype(np.int64))
            size += -(-init.nbytes // 8) * 8  # 8-byte aligned
        self._vr3 = np.array(vr3 or [0], dtype=np.uint32)
        self._pos = np.concatenate(pos or [np.zeros(0, dtype=np.int64)]).astype(np.int64)
        if not len(self._pos):
            self._pos = np.zeros(1, dtype=np.int64)
        self._hold = np.zeros(max(size, 8), dtype=np.uint8)
        for off, init in regions:
            self._hold[off:off + init.nbytes] = init.view(np.uint8)

    # read from what the kernel writes as it goes, so a signal raised right after the
    # call still finds how far it got
    @property
    def ticks_recorded(self) -> int:
        return self._out.ticks_recorded

    @ticks_recorded.setter
    def ticks_recorded(self, value: int) -> None:
        self._out.ticks_recorded = value

    @property
    def ticks_stepped(self) -> int:
        return self._out.ticks_stepped

    @ticks_stepped.setter
    def ticks_stepped(self, value: int) -> None:
        self._out.ticks_stepped = value

    def evaluate(self, tick: int, t: float, row: np.ndarray, prev: np.ndarray | None) -> None:
        self.python.evaluate(tick, t, row, prev)

    def step(self, t: float, h: float) -> None:
        self.python.step(t, h)

    def run(self, first: int, rows: np.ndarray, prev: np.ndarray | None, start: float,
            h: float, timed: Mapping[int, int]) -> None:
        n = len(rows)
        if self._timed is None or self._timed[0] is not timed:  # once per Master.run
            keys = np.array(sorted(timed), dtype=np.int64)
            self._timed = (timed, keys, np.array([timed[k] for k in keys.tolist()],
                                                 dtype=np.int64))
        _, keys, values = self._timed
        lo, hi = np.searchsorted(keys, [first, first + n])
        ticks, weights = keys[lo:hi], values[lo:hi]
        out = self._out
        assert rows.flags.c_contiguous and rows.dtype == np.float64
        for u in self.units:
            u.check_healthy()
        self._ns[:] = 0
        result = self._lib.znn_run_block(
            ctypes.byref(self._plan), first, n, rows.ctypes.data,
            None if prev is None else prev.ctypes.data, start, h,
            ticks.ctypes.data, weights.ctypes.data, len(ticks), ctypes.byref(out))
        for u, ns in zip(self.units, self._ns.tolist(), strict=True):
            for f, v in zip(FUNCTIONS3 if _is_fmi3(u) else FUNCTIONS, ns, strict=True):
                if v:
                    u.wall_ns[f] += v
        if self.ticks_stepped > first:  # as FmuUnit.do_step leaves it
            for u in self.units:
                u.time = (start + (self.ticks_stepped - 1) * h) + h
        if result == DONE:
            return
        tick = self.ticks_stepped
        t = start + tick * h
        if result == NON_FINITE:
            gets = [c for c in self.plan.sequence[:out.index]
                    if isinstance(c, Call) and c.is_get and c.in_row]
            raise_non_finite(self.plan, self.cur, gets, rows[tick - first], t)
            raise AssertionError("the kernel's screen and the Python one disagree")
        if out.phase == IN_STEP:
            k = int(self._steps[out.index])
            for j in range(out.index):  # the units before it finished the step
                self.units[int(self._steps[j])].time = t + h
            self.units[k].time = t
            if result == STEP_FLAGS:
                self.units[k].check_step_flags(out.mark)
            self.units[k].check_status(self.units[k]._STEP, out.status, out.mark)
        else:
            c = (self.plan.delayed if out.phase == IN_DELAYED else self.plan.sequence)[out.index]
            unit = self.units[index_of(self.units, c.unit)]
            if result == INEXACT:
                raise unit.inexact(c.fmi, c.names)
            unit.check_status(c.fmi, out.status, out.mark)
        raise AssertionError("a failed status passed the choke point")


def index_of(units: Sequence[Unit], name: str) -> int:
    return next(i for i, u in enumerate(units) if u.name == name)
