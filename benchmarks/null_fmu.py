"""A do-nothing FMI 2.0 co-simulation FMU in C, for the master's own cost per tick.

``NullUnit.fmu``: ``y[1..n]`` Real outputs (no feedthrough), ``u[1..n]`` Real inputs; get
and set copy values, doStep does nothing. Compiled with the native FMUs' compiler.

    from null_fmu import build_null_fmu, master_alone_us
    path = build_null_fmu(out_dir, n=6)
    master_alone_us(path, "kernel")   # us per tick, 4 of them in a ring

Also ``machine()``: the line naming the machine that every benchmark prints.
"""

from __future__ import annotations

import os
import platform
import subprocess
import tempfile
import time
import uuid
import zipfile
from pathlib import Path

from components.fmu.native.build import compiler, fmi_headers_dir, host_platform
from orchestrator.cosim.fmu_unit import FmuUnit
from orchestrator.cosim.master import Connection, Master

C_SOURCE = r"""
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#define NV (2 * N)
typedef struct { double v[NV]; } Inst;
#define OK_1(name, ...) fmi2Status name(__VA_ARGS__) { return fmi2OK; }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type t, fmi2String guid,
                              fmi2String res, const fmi2CallbackFunctions *cb,
                              fmi2Boolean vis, fmi2Boolean log) {
    return calloc(1, sizeof(Inst));
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stop_on, fmi2Real stop) {
    return fmi2OK;
}
OK_1(fmi2EnterInitializationMode, fmi2Component c)
OK_1(fmi2ExitInitializationMode, fmi2Component c)
OK_1(fmi2Terminate, fmi2Component c)
OK_1(fmi2Reset, fmi2Component c)
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real v[]) {
    Inst *in = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NV) return fmi2Error; v[k] = in->v[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) {
    Inst *in = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= NV) return fmi2Error; in->v[vr[k]] = v[k]; }
    return fmi2OK;
}
#define NONE(name, T) \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) { \
        return n ? fmi2Error : fmi2OK; }
NONE(fmi2GetInteger, fmi2Integer)
NONE(fmi2GetBoolean, fmi2Boolean)
NONE(fmi2GetString, fmi2String)
NONE(fmi2SetInteger, const fmi2Integer)
NONE(fmi2SetBoolean, const fmi2Boolean)
NONE(fmi2SetString, const fmi2String)
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
    size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
    size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
    size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean last) {
    return fmi2OK;
}
OK_1(fmi2CancelStep, fmi2Component c)
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    return fmi2Discard;
}
"""


def model_description(n: int, guid: str) -> str:
    outs = "".join(f'<ScalarVariable name="y[{i}]" valueReference="{i - 1}" '
                   f'causality="output" variability="continuous"><Real/></ScalarVariable>'
                   for i in range(1, n + 1))
    ins = "".join(f'<ScalarVariable name="u[{i}]" valueReference="{n + i - 1}" '
                  f'causality="input" variability="continuous"><Real start="0"/>'
                  f'</ScalarVariable>' for i in range(1, n + 1))
    unknowns = "".join(f'<Unknown index="{i}" dependencies=""/>' for i in range(1, n + 1))
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiModelDescription fmiVersion="2.0" '
            f'modelName="NullUnit" guid="{guid}" generationTool="znn-cosim benchmarks" '
            f'variableNamingConvention="structured"><CoSimulation modelIdentifier="null_unit" '
            f'canHandleVariableCommunicationStepSize="true"/><ModelVariables>{outs}{ins}'
            f'</ModelVariables><ModelStructure><Outputs>{unknowns}</Outputs><InitialUnknowns>'
            f'{unknowns}</InitialUnknowns></ModelStructure></fmiModelDescription>\n')


def build_null_fmu(out_dir: Path, n: int = 6) -> Path:
    """``out_dir/NullUnit.fmu`` with ``n`` outputs and ``n`` inputs."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plat = host_platform()
    with tempfile.TemporaryDirectory(prefix="znn_null_") as tmp:
        src = Path(tmp) / "null_unit.c"
        src.write_text(C_SOURCE)
        lib = Path(tmp) / "null_unit.so"
        cmd = [*compiler(plat), "-O2", "-fPIC", "-shared", f"-DN={n}",
               f"-I{fmi_headers_dir()}", str(src), "-o", str(lib)]
        subprocess.run(cmd, check=True, capture_output=True)
        fmu = out_dir / "NullUnit.fmu"
        with zipfile.ZipFile(fmu, "w") as z:
            z.writestr("modelDescription.xml", model_description(n, str(uuid.uuid4())))
            z.write(lib, f"binaries/{plat}/null_unit.so")
            z.write(src, "sources/null_unit.c")
    return fmu


def master_alone_us(fmu: Path, executor: str, ticks: int = 20000) -> float:
    """Per-tick cost (us) of the master with 4 do-nothing FMUs ``fmu`` in a ring, 6 values a
    link, run by ``executor`` ("kernel" or "python")."""
    units = [FmuUnit(f"u{i}", fmu) for i in range(4)]
    try:
        for u in units:
            u.setup(0.0, {})
        conns = [Connection(f"u{i}", f"y[{k}]", f"u{(i + 1) % 4}", f"u[{k}]")
                 for i in range(4) for k in range(1, 7)]
        m = Master(units, conns, 0.0, ticks * 1e-3, 1e-3, keep=False, executor=executor)
        t0 = time.perf_counter()
        m.run()
        return (time.perf_counter() - t0) / ticks * 1e6
    finally:
        for u in units:
            u.close()


def machine() -> str:
    """CPU, cores this process may use, load average, system and Python."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        info = dict(line.split(":", 1) for line in out.splitlines() if ":" in line)
        cpu = info.get("Model name", "").strip()
    except OSError:
        cpu = platform.processor()
    return (f"{cpu}, {len(os.sched_getaffinity(0))} cores, load average "
            f"{os.getloadavg()[0]:.2f}, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")
