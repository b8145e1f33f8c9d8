"""FmuUnit: any FMI 2.0 co-simulation FMU (ours or foreign) as a :class:`Unit`, via fmpy.

Every FMI call goes through one choke point, :meth:`FmuUnit._call`, which checks the
status. fmi2OK and fmi2Warning pass; anything else raises
``UnitError(unit, function, status, time, log message)`` with the FMU's log messages from
that call, and the instance is marked failed: from then on only ``fmi2FreeInstance`` may be
called on it (with pythonfmu a second call crashes the host process), which :meth:`close`
respects. Log messages arrive through our logger callback (fmpy's native proxy formats the
printf-style arguments cannot reach Python through ctypes, so a foreign FMU's message arrives
as its format string) and the last ones are kept per instance in ``log_messages``. One
module-level callback serves every instance and dispatches on ``componentEnvironment``
(fmpy's logger proxy keeps a single global target, which misroutes messages between
instances and dangles once that target is collected, so it is not used).

Calls go through ctypes prototypes on raw pointers (``fmi2_api``). The Python executor's
per-tick calls are bound once (``bind_get``/``bind_set``: partials of ``_call`` on raw
pointers into the row), so they keep the same checks; the C kernel calls the same
functions and hands their failing statuses to :meth:`check_status`. Inside ``Master.run``
only sampled ticks are timed (``Unit.timing_weight``).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import time
import weakref
from collections import deque
from collections.abc import Callable, Mapping
from ctypes import c_void_p
from pathlib import Path
from typing import Any

import fmpy
import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import (
    fmi2CallbackFunctions,
    fmi2FMUstate,
)

from orchestrator.cosim.fmi2_api import (
    ALLOCATE,
    DISCARD,
    FREE,
    KEYS,
    LAST_SUCCESSFUL_TIME,
    LIFECYCLE,
    LOGGER,
    OPTIONAL,
    PROTOTYPES,
    TERMINATED,
    UNITS,
    WARNING,
    Buffers,
)
from orchestrator.cosim.fmu_state import FmuState, FmuStates
from orchestrator.cosim.fmu_values import FmuValues
from orchestrator.cosim.model_info import (
    ModelInfoError,
    binary_path,
    check_runnable,
    check_supported,
    dependencies_from,
    description_read,
    dir_has,
    status_name,
    variables_from,
)
from orchestrator.cosim.units import Unit, UnitError, UnitTerminated
from orchestrator.cosim.unpacked import release, unpacked

_perf_ns = time.perf_counter_ns
# the FMI call suffix of the types the signal row holds as int32 (fmi2Get<suffix>)
_INT_CALLS = {"Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}


def _load_library(folder: Path, md, fmu: Path) -> ctypes.CDLL:
    """The FMU's shared library, loaded as fmpy loads it (from its own folder, as some
    libraries expect to find their dependencies), without fmpy's wrappers of every
    function: the unit binds the ones it calls (``_bind``)."""
    path = folder / binary_path(md)
    library_dir = path.parent
    if not path.is_file():
        raise FileNotFoundError(f"Cannot find shared library {path}.")
    cwd = os.getcwd()
    os.chdir(library_dir)
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:  # not a library, or one for another machine
        raise ModelInfoError(f"{fmu}: cannot load {path.name}: {exc}") from None
    finally:
        os.chdir(cwd)


_DESCRIPTIONS: dict[Path, Any] = {}  # by verified cache folder: its content is its name


def _model_description(folder: Path, cached: bool, fmu: Path):
    """The description of ``fmu`` unpacked in ``folder`` (as the checks read it, if they did)."""
    if not cached:
        return read_model_description(str(folder / "modelDescription.xml"))
    if folder not in _DESCRIPTIONS:
        _DESCRIPTIONS[folder] = description_read(fmu) or read_model_description(
            str(folder / "modelDescription.xml"))
    return _DESCRIPTIONS[folder]


class FmuUnit(FmuValues, FmuStates, Unit):
    """Drives one FMI 2.0 co-simulation FMU (a ``.fmu`` file or an unzipped folder).
    ``fmu3_unit.Fmu3Unit`` drives FMI 3.0 ones with the same choke point; ``open_fmu``
    picks the one an FMU needs."""

    # the FMI API this class calls: prototypes, optional ones, those without a status,
    # and the names of the teardown calls
    _PROTOTYPES, _OPTIONAL, _LIFECYCLE = PROTOTYPES, OPTIONAL, LIFECYCLE
    _FREE, _TERMINATE, _FREE_STATE = "fmi2FreeInstance", "fmi2Terminate", "fmi2FreeFMUstate"
    _STEP = "fmi2DoStep"
    _status_name = staticmethod(status_name)

    def __init__(self, name: str, fmu: str | Path, *, log_size: int = 200,
                 log_sink: Callable[[str, int, str, str], None] | None = None,
                 logging_on: bool = True):
        self.name = name
        self.fmu_path = Path(fmu)
        self.unpack_s = 0.0  # s spent unpacking (or verifying the cached copy)
        self._own_dir = False  # a private temporary copy, removed on every exit path
        self._cached = False   # the shared, verified cache folder (unpacked.py)
        self.unzip_dir = self.fmu_path
        self._c = None
        self._dll = None
        self._failed: str | None = None
        self._closed = False
        self._initialized = False
        self.time = 0.0
        self.log_messages: deque[tuple[int, str, str]] = deque(maxlen=log_size)
        self._log_seq = 0
        self.log_count = ctypes.c_int64(0)
        self._log_sink = log_sink
        self._logging_on = logging_on  # pythonfmu forwards no message at all without it
        self._live_states: dict[int, fmi2FMUstate] = {}
        self._bound: list[tuple[Buffers, np.ndarray]] = []  # alive while bound calls are
        self._fast: dict[str, Any] = {}
        # FMI function -> ns spent in it (Unit.timing); every key present: no .get per call
        self.wall_ns: dict[str, int] = dict.fromkeys(self._PROTOTYPES, 0)
        try:
            if not self.fmu_path.is_dir():
                t0 = _perf_ns()
                self.unzip_dir, self._cached = unpacked(self.fmu_path)
                self._own_dir = not self._cached
                self.unpack_s = (_perf_ns() - t0) * 1e-9
            md = _model_description(self.unzip_dir, self._cached, self.fmu_path)
            check_supported(md, str(self.fmu_path))
            check_runnable(dir_has(self.unzip_dir), md, str(self.fmu_path))
            self.model_description = md
            self.model_name = md.modelName
            cs = md.coSimulation
            self.can_get_state = bool(cs.canGetAndSetFMUstate)
            self.can_serialize_state = bool(cs.canSerializeFMUstate)
            self.variables = variables_from(md)
            self.dependencies = dependencies_from(md)
            self._dll = _load_library(self.unzip_dir, md, self.fmu_path)
            self._fn = self._bind(self._dll)
            self._fast = {k: f for k, f in self._fn.items() if k not in self._LIFECYCLE}
        except BaseException:
            self._cleanup_dir()
            raise

    # --- binding --------------------------------------------------------------------------
    def _bind(self, dll) -> dict[str, Any]:
        fns = {}
        for fname, (restype, argtypes) in self._PROTOTYPES.items():
            try:
                addr = ctypes.cast(getattr(dll, fname), c_void_p).value
            except AttributeError:
                if fname in self._OPTIONAL:
                    continue
                raise ModelInfoError(f"{self.fmu_path}: the FMU does not export {fname}, "
                                     "which FMI 2.0 requires and this master calls") from None
            fns[fname] = ctypes.CFUNCTYPE(restype, *argtypes)(addr)
        return fns

    # --- the choke point -----------------------------------------------------------------
    def _call(self, fname: str, *args: Any) -> Any:
        """Call FMI function ``fname`` with ``args`` (after the instance); check the status.
        ``_fast`` holds the status-returning calls of a healthy instance (emptied when it
        fails), so on the per-tick path one lookup finds the function."""
        fn = self._fast.get(fname) or self._usable(fname)
        mark = self._log_seq
        w = self.timing_weight  # 0 on the ticks Master.run does not sample
        if w:
            t0 = _perf_ns()
            status = fn(self._c, *args)
            self.wall_ns[fname] += (_perf_ns() - t0) * w
        else:
            status = fn(self._c, *args)
        if status <= WARNING:
            return status
        return self.check_status(fname, status, mark)

    def _usable(self, fname: str):
        """``fname`` outside ``_fast``: refused on a failed instance or when missing."""
        if fname != self._FREE:
            self.check_healthy(fname)
        fn = self._fn.get(fname)
        if fn is None:
            self._fail(self._failed or fname)
            raise UnitError(self.name, fname, "missing", self.time,
                            f"the FMU does not export {fname}")
        return fn

    def _instantiate(self, *args: Any) -> c_void_p:
        mark = self._log_seq
        result = self._usable("fmi2Instantiate")(*args)
        if not result:
            self._fail("fmi2Instantiate")
            raise UnitError(self.name, "fmi2Instantiate", "NULL", self.time,
                            self._messages_since(mark))
        return c_void_p(result)

    def check_status(self, fname: str, status: int, mark: int) -> int:
        """The status of a per-tick call ``fname`` made with ``mark`` log messages before
        it (also by the C kernel): passes fmi2OK and fmi2Warning, else raises."""
        if status <= WARNING:
            return status
        if status == DISCARD and fname == "fmi2DoStep":
            self._discarded(mark)  # raises: terminated by request, or failed
        self._fail(fname)
        label = self._status_name(status) or f"status {status}"
        raise UnitError(self.name, fname, label, self.time, self._messages_since(mark))

    def check_healthy(self, fname: str | None = None) -> None:
        """Raise if the instance failed: only fmi2FreeInstance may be called on it."""
        if self._failed is not None:
            raise UnitError(self.name, fname or self._STEP,
                            "not called", self.time, f"the instance failed in {self._failed}; "
                            f"only {self._FREE} may be called on it")

    @property
    def needs_interpreter(self) -> bool:
        """A pythonfmu FMU: its slave runs in this interpreter."""
        tool = self.model_description.generationTool or ""
        return "PythonFMU" in tool or (self.unzip_dir / "resources" / "slavemodule.txt").exists()

    def _discarded(self, mark: int) -> None:
        """``fmi2DoStep`` returned fmi2Discard: raise UnitTerminated when the FMU asks to
        end the simulation (``fmi2Terminated``), else UnitError (it could not finish the
        step, and this master does not retry with a smaller step). The status queries are
        checked here, as part of the choke point: an FMU without them did not ask, nor did
        one that logged an error (fmi2Error or worse) during the step."""
        flag, t_last = ctypes.c_int(0), ctypes.c_double(self.time)
        ask_bool, ask_real = self._fn.get("fmi2GetBooleanStatus"), \
            self._fn.get("fmi2GetRealStatus")
        new = self._log_seq - mark
        logged_error = new > 0 and any(st > DISCARD for st, _, _ in
                                       list(self.log_messages)[-new:])
        # an FMU that logs an error while discarding failed, whatever it says after
        # (pythonfmu reports fmi2Terminated after any step that returned false)
        if not logged_error and ask_bool is not None \
                and ask_bool(self._c, TERMINATED, ctypes.byref(flag)) <= WARNING and flag.value:
            if ask_real is None or ask_real(self._c, LAST_SUCCESSFUL_TIME,
                                            ctypes.byref(t_last)) > WARNING:
                t_last.value = self.time  # no answer: only the step's start is sure
            # from now on only getters, fmi2Terminate and fmi2FreeInstance are allowed
            self._fast.pop("fmi2DoStep", None)
            msgs = self._messages_since(mark) if self._log_seq > mark else ""
            stop = UnitTerminated(self.name, self.time, t_last.value, msgs)
            self.time = t_last.value
            raise stop
        self._fail("fmi2DoStep")
        raise UnitError(self.name, "fmi2DoStep", "fmi2Discard", self.time,
                        self._messages_since(mark) + " (the FMU did not finish the step and "
                        "did not ask to terminate; this master does not retry steps)")

    def _fail(self, fname: str) -> None:
        self._failed = fname
        self._fast = {}

    def _messages_since(self, mark: int) -> str:
        new = self._log_seq - mark
        msgs = list(self.log_messages)[-new:] if new > 0 else []
        if not msgs and self.log_messages:
            msgs = [self.log_messages[-1]]
        return " | ".join(m for _, _, m in msgs) if msgs else "(no log message)"

    def _on_log(self, status, category, message) -> None:
        def text(b):
            return b.decode("utf-8", "replace") if b else ""
        entry = (int(status), text(category), text(message))
        self.log_messages.append(entry)
        self._log_seq += 1
        self.log_count.value = self._log_seq  # read by the C kernel before each call
        if self._log_sink is not None:
            try:
                self._log_sink(self.name, *entry)
            except Exception:  # a broken sink must not unwind through C
                pass

    @property
    def failed(self) -> bool:
        return self._failed is not None

    # --- life cycle ----------------------------------------------------------------------
    def _begin_setup(self, start_time: float) -> None:
        """What setup does first in both FMI versions: once only, the start time (s), and
        this unit's key for the log callback."""
        if self._c is not None or self._closed:
            raise RuntimeError(f"{self.name}: setup() may be called once")
        self.time = float(start_time)
        self._log_key = next(KEYS)
        UNITS[self._log_key] = weakref.ref(self)

    def setup(self, start_time: float, parameters: Mapping[str, Any],
              stop_time: float | None = None, tolerance: float | None = None) -> None:
        self._begin_setup(start_time)
        cb = fmi2CallbackFunctions()
        cb.logger = LOGGER
        cb.allocateMemory = ALLOCATE
        cb.freeMemory = FREE
        cb.componentEnvironment = self._log_key
        self._callbacks = cb  # keep alive as long as the instance
        resources = (self.unzip_dir / "resources").resolve().as_uri().encode()
        self._c = self._instantiate(self.name.encode(), 1,
                                    self.model_description.guid.encode(), resources,
                                    ctypes.addressof(cb), 0, int(self._logging_on))
        self._call("fmi2SetupExperiment", int(tolerance is not None),
                   float(tolerance or 0.0), float(start_time),
                   int(stop_time is not None), float(stop_time or 0.0))
        self._call("fmi2EnterInitializationMode")
        self.set_values(parameters)
        self._call("fmi2ExitInitializationMode")
        self._initialized = True

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        self._call("fmi2DoStep", t, h, 1)
        self.time = t + h

    # --- teardown ------------------------------------------------------------------------
    def close(self) -> None:
        """Terminate (if healthy) and free the instance, unload, delete the unzip folder."""
        if self._closed:
            return
        self.terminate_error: UnitError | None = None
        try:
            if self._c is not None:
                if self._failed is None:
                    try:
                        for ptr in list(self._live_states.values()):
                            self._call(self._FREE_STATE, ctypes.addressof(ptr))
                        self._live_states.clear()
                        if self._initialized:
                            self._call(self._TERMINATE)
                    except UnitError as e:
                        self.terminate_error = e
                self._usable(self._FREE)(self._c)
                self._live_states.clear()
        finally:
            self._closed = True
            self._c = None
            if self._dll is not None:
                try:
                    fmpy.freeLibrary(self._dll._handle)
                except Exception:
                    pass
                self._dll = None
            self._bound.clear()
            self._fast = {}
            UNITS.pop(getattr(self, "_log_key", 0), None)
            self._cleanup_dir()

    def _cleanup_dir(self) -> None:
        if self._own_dir:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)
            self._own_dir = False
        elif self._cached:
            release(self.unzip_dir)
            self._cached = False

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def open_fmu(name: str, fmu: str | Path, **kwargs) -> FmuUnit:
    """The unit of FMU ``fmu`` (file or unzipped folder): an FmuUnit for FMI 2.0, an
    ``Fmu3Unit`` for FMI 3.0; ``kwargs`` as FmuUnit takes them."""
    from orchestrator.cosim.model_info import fmi_version_of

    if (fmi_version_of(Path(fmu)) or "").startswith("3."):
        from orchestrator.cosim.fmu3_unit import Fmu3Unit

        return Fmu3Unit(name, fmu, **kwargs)
    return FmuUnit(name, fmu, **kwargs)


__all__ = ["FmuUnit", "FmuState", "open_fmu"]
