"""Compile a hand-written C FMU folder here (``c_path/``, ``c_types/``, ...) with fmpy's
build tooling (CMake + cc).

Each folder holds ``modelDescription.xml`` and ``sources/<modelIdentifier>.c``; the FMU
is named after the model (``CTypes.fmu`` for ``c_types``).
"""

from __future__ import annotations

import shutil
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
    build = out_dir / f"{folder_name}_build"
    build.mkdir(parents=True, exist_ok=True)
    build_platform_binary(unzip, build)
    fmu = out_dir / f"{model_name}.fmu"
    create_zip_archive(fmu, unzip)
    return fmu


def build_c_path_fmu(out_dir: Path) -> Path:
    """Build ``CPath.fmu`` (the paper's circle path in C) into ``out_dir``."""
    return build_c_fmu("c_path", out_dir)
