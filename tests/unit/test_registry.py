"""``components.REGISTRY``: every model is listed under its FMU name, and a model's package
is imported only when its class is looked up, so a run loads the models it names alone.
The import cases run in fresh processes (the test session has imported every model)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import components
from components import REGISTRY

ROOT = Path(__file__).resolve().parents[2]


def loaded_models(body: str) -> list[str]:
    """The model packages (components/<model>/) a fresh process has imported after body."""
    script = body + (
        "\nimport json, sys\nfrom components import MODELS\n"
        "print(json.dumps(sorted(p for p, _ in MODELS.values()"
        " if f'components.{p}' in sys.modules)))")
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])


def test_every_model_is_listed_under_its_fmu_name():
    for name in REGISTRY:
        assert REGISTRY[name].fmu_name == name
    packages = {p.parent.name for p in (ROOT / "components").glob("*/component.py")}
    assert {package for package, _ in components.MODELS.values()} == packages


def test_the_classes_are_attributes_of_the_package():
    for name, (package, cls) in components.MODELS.items():
        assert getattr(components, cls) is REGISTRY[name]
        assert REGISTRY[name].__module__.startswith(f"components.{package}.")
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        components.Nope  # noqa: B018
    assert REGISTRY.get("Nope") is None
    with pytest.raises(KeyError):
        REGISTRY["Nope"]


def test_listing_and_testing_names_imports_no_model():
    assert loaded_models("from components import REGISTRY\n"
                         "assert 'CabinRobot' in REGISTRY and 'Nope' not in REGISTRY\n"
                         "assert len(list(REGISTRY)) == len(REGISTRY) == 10") == []


def test_a_scenario_loads_only_the_models_it_names():
    assert loaded_models(
        "from orchestrator.cosim.scenario import load_scenario\n"
        "load_scenario('paper_circle_causal')") == [
            "cabin_robot", "causal_znn_controller", "disturbance", "path"]


def test_a_lookup_imports_that_model_alone():
    assert loaded_models("from components import REGISTRY\nREGISTRY['Disturbance']") == \
        ["disturbance"]
    assert loaded_models("from components import CabinRobot") == ["cabin_robot"]
