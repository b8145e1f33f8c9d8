"""Compile a hand-written C FMU folder here (``c_path/``, ``c_types/``, ...) with fmpy's
build tooling (CMake + cc), or with zig cc where there is no cc.

Each folder holds ``modelDescription.xml`` and ``sources/<modelIdentifier>.c``; the FMU
is named after the model (``CTypes.fmu`` for ``c_types``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
C_FMU_FOLDERS = ("c_path", "c_types", "c_stair", "c_counter")


def build_c_fmu(folder_name: str, out_dir: Path) -> Path:
    """Build the C FMU in ``tests/foreign/<folder_name>`` into ``out_dir``; return the
    ``<modelName>.fmu`` path (it holds sources, binary and modelDescription)."""
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive

    source = HERE / folder_name
    if not (source / "modelDescription.xml").is_file():
        raise FileNotFoundError(f"no C FMU folder {source} (known: {', '.join(C_FMU_FOLDERS)})")
    model_name = ET.parse(source / "modelDescription.xml").getroot().get("modelName")
    out_dir = Path(out_dir)
    unzip = out_dir / f"{folder_name}_unzipped"
    shutil.rmtree(unzip, ignore_errors=True)
    shutil.copytree(source, unzip, ignore=shutil.ignore_patterns("README.md"))
    if shutil.which("cc") or os.environ.get("CC"):
        build = out_dir / f"{folder_name}_build"
        build.mkdir(parents=True, exist_ok=True)
        build_platform_binary(unzip, build)
    else:  # no system compiler (nor, then, CMake's): zig's, as our own build does
        _zig_build(unzip, model_name)
    fmu = out_dir / f"{model_name}.fmu"
    create_zip_archive(fmu, unzip)
    return fmu


def _zig_build(unzip: Path, model_name: str) -> None:
    """binaries/<platform>/<modelIdentifier>.so from sources/*.c with our build's compiler
    (``zig cc`` here) and fmpy's FMI headers."""
    from components.fmu.native.build import compiler, fmi_headers_dir, host_platform

    ident = ET.parse(unzip / "modelDescription.xml").getroot().find("CoSimulation").get(
        "modelIdentifier")
    plat = host_platform()
    out = unzip / "binaries" / plat / f"{ident}.so"
    out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run([*compiler(plat), "-O2", "-shared", "-fPIC", f"-I{fmi_headers_dir()}",
                    *map(str, sorted((unzip / "sources").glob("*.c"))), "-o", str(out),
                    "-lm"], check=True, capture_output=True, text=True)


def build_c_path_fmu(out_dir: Path) -> Path:
    """Build ``CPath.fmu`` (the paper's circle path in C) into ``out_dir``."""
    return build_c_fmu("c_path", out_dir)
