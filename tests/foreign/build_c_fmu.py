"""Compile the hand-written C FMU in ``c_path/`` with fmpy's build tooling (CMake + cc)."""

from __future__ import annotations

import shutil
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build_c_path_fmu(out_dir: Path) -> Path:
    """Build ``CPath.fmu`` (sources, binary, modelDescription) into ``out_dir``."""
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive

    unzip = out_dir / "c_path_unzipped"
    shutil.rmtree(unzip, ignore_errors=True)
    shutil.copytree(HERE / "c_path", unzip)
    build = out_dir / "c_path_build"
    build.mkdir(parents=True, exist_ok=True)
    build_platform_binary(unzip, build)
    fmu = out_dir / "CPath.fmu"
    create_zip_archive(fmu, unzip)
    return fmu
