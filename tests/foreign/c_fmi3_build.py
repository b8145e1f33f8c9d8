"""Build the hand-written FMI 3.0 C test FMUs here (``c_fmi3_types/``, ``c_fmi3_arrays/``)
with the system cc (else zig cc, as our own build) and fmpy's FMI 3 headers, and derive
from them the FMUs the master must refuse (:func:`refused_variant`).

Each folder holds ``modelDescription.xml`` and ``sources/<modelIdentifier>.c``, which
includes the shared plumbing ``c_fmi3_common/fmi3_common.h`` and ``.c`` (copied into the
FMU's sources). The FMU is named after the model (``CFmi3Types.fmu``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
C_FMI3_FOLDERS = {"c_fmi3_types": "CFmi3Types", "c_fmi3_arrays": "CFmi3Arrays"}
PLATFORM_TUPLE = "x86_64-linux"  # FMI 3's name of the folder fmpy loads on this platform


def build_c_fmi3_fmu(folder_name: str, out_dir: Path) -> Path:
    """Build ``tests/foreign/<folder_name>`` into ``out_dir``; return its ``.fmu``."""
    from fmpy.util import create_zip_archive

    from components.fmu.native.build import compiler, fmi_headers_dir, host_platform

    source = HERE / folder_name
    root = ET.parse(source / "modelDescription.xml").getroot()
    ident = root.find("CoSimulation").get("modelIdentifier")
    unzip = Path(out_dir) / f"{folder_name}_unzipped"
    shutil.rmtree(unzip, ignore_errors=True)
    shutil.copytree(source, unzip, ignore=shutil.ignore_patterns("README.md"))
    for part in ("fmi3_common.c", "fmi3_common.h"):
        shutil.copy2(HERE / "c_fmi3_common" / part, unzip / "sources")
    out = unzip / "binaries" / PLATFORM_TUPLE / f"{ident}.so"
    out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run([*compiler(host_platform()), "-O2", "-shared", "-fPIC",
                    f"-I{fmi_headers_dir()}", f"-I{unzip / 'sources'}",
                    str(unzip / "sources" / f"{ident}.c"), "-o", str(out), "-lm"],
                   check=True, capture_output=True, text=True)
    fmu = Path(out_dir) / f"{root.get('modelName')}.fmu"
    create_zip_archive(fmu, unzip)
    return fmu


# the modelDescription edits that make an FMU need what the master does not use
_VARIANTS = {
    # a clock: only event mode drives it (FMI 3.0, section 4.1.4)
    "clocks": ("  </ModelVariables>",
               '    <Clock name="tick" valueReference="99" causality="input" '
               'intervalVariability="triggered"/>\n  </ModelVariables>'),
    # no co-simulation interface: a model exchange FMU
    "model_exchange": (re.compile(r"<CoSimulation "), "<ModelExchange "),
    "scheduled_execution": (re.compile(r"<CoSimulation "), "<ScheduledExecution "),
}


def refused_variant(fmu: Path, feature: str, out_dir: Path) -> Path:
    """A copy of ``fmu`` whose modelDescription needs ``feature`` (clocks, model_exchange,
    scheduled_execution): the same binary, a description the master must refuse."""
    import zipfile

    old, new = _VARIANTS[feature]
    out = Path(out_dir) / f"{fmu.stem}_{feature}.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                text = old.sub(new, text) if isinstance(old, re.Pattern) else \
                    text.replace(old, new)
                data = text.encode()
            dst.writestr(item, data)
    return out
