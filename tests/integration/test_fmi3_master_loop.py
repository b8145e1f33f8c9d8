"""Every bundled scenario on the FMI 3.0 builds of our native models (``fmus/fmi3/``, each
vector port one array variable): the same bits as on the FMI 2.0 builds, under the C
kernel, and under the Python executor for the default loop. Where a model has no FMI 3
build (a pythonfmu-only model) its FMI 2 build stays, so those scenarios mix versions.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from orchestrator.cosim.scenario import FMU_DIR, SCENARIO_DIR, check_scenario
from orchestrator.run.session import Simulation
from tests.fmi3_support import FMI3_FOLDER, build_and_skip_unless_master_runs

STOP = 0.6  # s: a block of 500 ticks and part of the next
_FMU = re.compile(r'"\.\./fmus/(\w+)\.fmu"')


@pytest.fixture(scope="module")
def fmi3_dir(project_fmus) -> Path:
    names = sorted({m for p in SCENARIO_DIR.glob("*.toml") for m in _FMU.findall(p.read_text())})
    from components import REGISTRY

    return build_and_skip_unless_master_runs(
        [n for n in names if n in {c.fmu_name for c in REGISTRY.values()}], project_fmus)


def _rows(text: str, executor: str = "auto") -> tuple[bytes, list, str, str | None]:
    with Simulation(check_scenario(text, stop_time=STOP), keep_results=True,
                    executor=executor) as sim:
        sim.run()
        m = sim.master
        return (m.results[:m.ticks_done].tobytes(), m.plan.signals, m.executor.name,
                m.executor_reason)


@pytest.mark.parametrize("path", sorted(p for p in SCENARIO_DIR.glob("*.toml")
                                        if FMI3_FOLDER not in p.stem), ids=lambda p: p.stem)
def test_every_bundled_scenario_on_the_fmi3_builds_gives_the_same_bits(path, fmi3_dir):
    text = path.read_text()
    fmi2 = _FMU.sub(lambda m: f'"{FMU_DIR / m.group(1)}.fmu"', text)

    def fmi3_or_fmi2(m) -> str:
        f3 = fmi3_dir / f"{m.group(1)}.fmu"
        return f'"{f3 if f3.exists() else FMU_DIR / (m.group(1) + ".fmu")}"'

    fmi3 = _FMU.sub(fmi3_or_fmi2, text)
    assert fmi3 != fmi2  # at least one FMI 3 build
    rows2, signals2, ex2, _ = _rows(fmi2)
    rows3, signals3, ex3, why = _rows(fmi3)
    assert signals3 == signals2
    assert ex3 == ex2, why
    assert rows3 == rows2
    if path.stem == "paper_circle_causal":
        assert ex3 == "c-kernel", why
        assert _rows(fmi3, "python")[0] == rows2
