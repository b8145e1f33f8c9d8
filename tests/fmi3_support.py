"""Tests only: the FMI 3.0 builds a scenario names, and whether the master runs them yet.

A scenario names an FMI 3.0 build as ``fmus/fmi3/<Name>.fmu``. Until the master has an
FMI 3 unit it refuses such an FMU; :func:`skip_unless_master_runs` then skips with the
master's own reason (detected, so the tests run as soon as the master reads FMI 3).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

FMI3_FOLDER = "fmi3"


def fmi3_models(scenario: Path) -> list[str]:
    """The models a scenario file names as FMI 3.0 builds (``.../fmus/fmi3/<Name>.fmu``)."""
    comps = tomllib.loads(scenario.read_text()).get("components", {})
    return [Path(c["fmu"]).stem for c in comps.values()
            if "fmu" in c and Path(c["fmu"]).parent.as_posix().endswith(f"fmus/{FMI3_FOLDER}")]


def master_refusal(fmu: Path) -> str | None:
    """The master's reason for refusing an FMI 3.0 FMU, or None when it reads it."""
    from orchestrator.cosim.model_info import ModelInfoError, from_fmu

    try:
        from_fmu(fmu)
    except ModelInfoError as exc:
        return f"needs the FMI 3 unit in the master: {exc}"
    return None


def build_and_skip_unless_master_runs(names: list[str], fmu_dir: Path) -> Path:
    """Build the FMI 3.0 ``names`` into ``fmu_dir/fmi3`` and return that folder; skip the
    test while the master refuses FMI 3.0."""
    from components.fmu.build import ensure_built

    out = fmu_dir / FMI3_FOLDER
    ensure_built(names, out, flavour="fmi3")
    if (reason := master_refusal(out / f"{names[0]}.fmu")) is not None:
        pytest.skip(reason)
    return out
