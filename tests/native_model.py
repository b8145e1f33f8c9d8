"""One native model file driven from Python without the FMI plumbing (tests only).

:func:`compile_model` builds ``tests/native/model_driver.c`` with one model's C file and
its generated ports header into a shared library; :class:`NativeModel` steps it through
ctypes with the same (params, inputs, state) vocabulary as the in-process component, so a
test can run both side by side.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

from components.contract import Component, Kind, Type
from components.fmu.native.ports_header import ports_header
from orchestrator.cosim.units import Unit, UnitError, flat_variables

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "components" / "fmu" / "native"
DRIVER = ROOT / "tests" / "native" / "model_driver.c"


def c_compiler() -> str | None:
    return shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")


def model_source(component: type[Component]) -> Path:
    """components/<folder>/<FmuName>.c beside the component's Python module."""
    module = __import__(component.__module__, fromlist=["_"])
    return Path(module.__file__).resolve().parent / f"{component.fmu_name}.c"


def compile_model(component: type[Component], out_dir: Path) -> Path:
    """The driver + model shared library for ``component`` in ``out_dir``."""
    name = component.fmu_name
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{name}_ports.h").write_text(ports_header(component, "test"))
    lib = out_dir / f"lib{name}_driver.so"
    cmd = [c_compiler(), "-O2", "-shared", "-fPIC", "-ffp-contract=off", "-Wall", "-Werror",
           "-Wno-unused-variable",
           "-Wno-unused-function", f"-I{NATIVE}", f"-I{out_dir}",
           f"-DPORTS_HEADER=\"{name}_ports.h\"", str(DRIVER), str(model_source(component)),
           "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return lib


class NativeModel:
    """A ModelInstance of one compiled model: parameters, inputs, state, the four calls."""

    def __init__(self, component: type[Component], lib_path: Path) -> None:
        self.component = component
        lib = self.lib = ctypes.CDLL(str(lib_path))
        lib.drv_new.restype = ctypes.c_void_p
        for fn in ("drv_free", "drv_init", "drv_outputs"):
            getattr(lib, fn).argtypes = [ctypes.c_void_p]
        lib.drv_check.argtypes = [ctypes.c_void_p]
        lib.drv_advance.argtypes = [ctypes.c_void_p, ctypes.c_double]
        lib.drv_set_string.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p]
        lib.drv_errors.argtypes = [ctypes.c_void_p]
        lib.drv_errors.restype = ctypes.c_char_p
        lib.drv_bench.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                                  ctypes.POINTER(ctypes.c_double),
                                  ctypes.POINTER(ctypes.c_double)]
        for fn, ctype in (("drv_real", ctypes.c_double), ("drv_int", ctypes.c_int),
                          ("drv_state", ctypes.c_double)):
            getattr(lib, fn).argtypes = [ctypes.c_void_p]
            getattr(lib, fn).restype = ctypes.POINTER(ctype)
        self.handle = lib.drv_new()
        n = lib.drv_n_vars()
        self.r = np.ctypeslib.as_array(lib.drv_real(self.handle), (n,))
        self.i = np.ctypeslib.as_array(lib.drv_int(self.handle), (n,))
        ns = lib.drv_n_state()
        self.x = np.ctypeslib.as_array(lib.drv_state(self.handle), (max(ns, 1),))[:ns]
        self.vr = {port.name: (port, vr) for port, vr in component.layout()}

    def close(self) -> None:
        if self.handle:
            self.lib.drv_free(self.handle)
            self.handle = None

    def set(self, name: str, value) -> None:
        port, vr = self.vr[name]
        if port.type is Type.STRING:
            self.lib.drv_set_string(self.handle, vr, str(value).encode())
        elif port.type is Type.REAL:
            self.r[vr:vr + port.width] = np.asarray(value, dtype=float).reshape(-1)
        else:
            self.i[vr] = int(value)

    def set_all(self, values) -> None:
        for name, value in values.items():
            self.set(name, value)

    def check(self) -> list[str]:
        count = self.lib.drv_check(self.handle)
        messages = self.lib.drv_errors(self.handle).decode().splitlines()
        assert len(messages) == count, (count, messages)
        return messages

    def init(self) -> None:
        self.lib.drv_init(self.handle)

    def outputs(self) -> dict[str, np.ndarray]:
        self.lib.drv_outputs(self.handle)
        return {port.name: self.r[vr:vr + port.width].copy()
                for port, vr in self.component.layout() if port.kind is Kind.OUTPUT}

    def advance(self, h: float) -> int:
        return self.lib.drv_advance(self.handle, h)

    def bench(self, n: int, h: float) -> tuple[float, float]:
        """(ns per model_outputs, ns per model_outputs + model_advance)."""
        a, b = ctypes.c_double(), ctypes.c_double()
        self.lib.drv_bench(self.handle, n, h, ctypes.byref(a), ctypes.byref(b))
        return a.value, b.value


class NativeUnit(Unit):
    """A master unit over a :class:`NativeModel` (no FMI): lazy outputs as an FMU has them."""

    def __init__(self, name: str, component: type[Component], lib_path: Path) -> None:
        self.name, self.model_name = name, component.fmu_name
        self.component_cls = component
        self.model = NativeModel(component, lib_path)
        self.variables = flat_variables(component)
        self.dependencies = component.feedthrough()
        self._dirty = True

    def setup(self, start_time, parameters):
        for name, value in parameters.items():
            var = self.variables[name]
            if var.type == "Real":
                self.model.r[var.vr] = float(value)
            else:
                self.model.set(var.port, value)
        errors = self.model.check()
        if errors:
            raise UnitError(self.name, "exitInitializationMode", "fmi2Error", start_time,
                            "; ".join(errors))
        self.model.init()
        self._dirty = True

    def get_real(self, vrs):
        if self._dirty:
            self.model.lib.drv_outputs(self.model.handle)
            self._dirty = False
        return self.model.r[vrs]

    def set_real(self, vrs, values):
        self.model.r[vrs] = values
        self._dirty = True

    def do_step(self, t, h):
        if self.model.advance(h):
            raise UnitError(self.name, "fmi2DoStep", "fmi2Error", t,
                            self.model.lib.drv_errors(self.model.handle).decode())
        self._dirty = True

    def get_values(self, names):
        return {n: float(self.get_real(np.array([self.variables[n].vr]))[0]) for n in names}

    def set_values(self, values):
        for name, value in values.items():
            self.set_real(np.array([self.variables[name].vr]), np.array([float(value)]))

    def get_state(self):
        return self.model.x.copy(), self.model.r.copy()

    def set_state(self, state):
        self.model.x[:], self.model.r[:] = state
        self._dirty = True

    def close(self):
        self.model.close()
