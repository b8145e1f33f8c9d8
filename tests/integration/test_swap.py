"""Plant and controller exchanged by editing ``fmu = ...`` lines: the fixed ports at work.

Topology of every variant (the paper circle; the starred slot is the one swapped)::

    path  [Path.fmu] --Pd, Pd_dot--> controller* [ZnnController | BroydenController |
                                      ^   ^       ModelBasedController .fmu] --qdot--.
    noise [Disturbance.fmu] --zeta---'   |                                          v
                                         '--- Pa, Pa_dot, Pa_ddot, q --- plant* [CabinRobot |
                                                                 PneumaticCabinRobot .fmu]

(a) the bundled variants differ from paper_circle.toml only in fmu lines (plus a parameter
table where the new component's parameters differ) and run; (b) a component missing a port
is rejected before anything runs, naming the port; (c) the three swap-in components as
FMUs: fmpy-valid, bitwise equal to in-process through the master, state round trip.
"""

from __future__ import annotations

import difflib
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from components import (
    REGISTRY,
    BroydenController,
    CabinRobot,
    DesiredPath,
    Disturbance,
    ModelBasedController,
    PneumaticCabinRobot,
    ZnnController,
)
from orchestrator.cosim.fmu_unit import FmuUnit
from orchestrator.cosim.master import Connection, Master
from orchestrator.cosim.scenario import (
    FMU_DIR,
    SCENARIO_DIR,
    ScenarioError,
    check_scenario,
    load_scenario,
)
from orchestrator.cosim.units import InProcessUnit, flat_variables
from orchestrator.run.session import Simulation
from tests.fake_fmus import write_fake_fmu

pytestmark = pytest.mark.usefixtures("project_fmus")  # check_scenario builds nothing

ROOT = Path(__file__).resolve().parents[2]
STOP = 0.3  # s
PAPER_CIRCLE = SCENARIO_DIR / "paper_circle.toml"  # the variants are swaps of this file
# variant -> (component swapped, FMU model name in its place)
VARIANTS = {"circle_pneumatic": ("plant", "PneumaticCabinRobot"),
            "circle_broyden": ("controller", "BroydenController"),
            "circle_model_based": ("controller", "ModelBasedController")}
BASE_MODELS = {"path": "Path", "plant": "CabinRobot", "noise": "Disturbance",
               "controller": "ZnnController"}


def _tables(text: str) -> list[str | None]:
    """The TOML table each line belongs to (None before the first header)."""
    table, out = None, []
    for line in text.splitlines():
        m = re.match(r"\s*\[([^\]]+)\]", line)
        if m:
            table = m.group(1).strip()
        out.append(table)
    return out


def _connections(sc) -> set[tuple[str, str, str, str]]:
    return {(c.source, c.output, c.target, c.input) for c in sc.connections}


# --- (a) the bundled variants ---------------------------------------------------------------
@pytest.mark.parametrize("variant", VARIANTS)
def test_variant_differs_only_in_fmu_lines_and_justified_parameters(variant):
    role, model = VARIANTS[variant]
    base, text = PAPER_CIRCLE.read_text(), (SCENARIO_DIR / f"{variant}.toml").read_text()
    a, b = base.splitlines(), text.splitlines()
    ta, tb = _tables(base), _tables(text)
    changed_fmu = []
    for op, i1, i2, j1, j2 in difflib.SequenceMatcher(a=a, b=b, autojunk=False).get_opcodes():
        if op == "equal":
            continue
        for lines, tables, side in ((a[i1:i2], ta[i1:i2], "paper_circle"),
                                    (b[j1:j2], tb[j1:j2], variant)):
            for line, table in zip(lines, tables, strict=True):
                if line.startswith("description = "):
                    continue
                if re.match(r'fmu = "\.\./fmus/\w+\.fmu"', line):
                    changed_fmu.append((side, table, line))
                    continue
                # else: a line of the swapped component's parameter table
                assert table == f"components.{role}.parameters", (side, line)
    assert sorted(t for _, t, _ in changed_fmu) == [f"components.{role}"] * 2
    assert (variant, f"components.{role}", f'fmu = "../fmus/{model}.fmu"') in changed_fmu
    # the parameter lines that differ are justified: dropped ones are not parameters of the
    # new component, added ones are (and the pneumatic variant says so in its description)
    new = tomllib.loads(text)["components"][role].get("parameters", {})
    old = tomllib.loads(base)["components"][role].get("parameters", {})
    params = {p.name for p in REGISTRY[model].ports if p.kind.value == "parameter"}
    assert set(new) <= params
    for key in set(old) - set(new):
        assert key not in params, f"{key} dropped although {model} has it"
    for key, value in new.items():
        assert key in old and old[key] == value or f"{key} = " in text.splitlines()[0], key


def test_pneumatic_default_would_equal_the_ideal_plant():
    """Why the pneumatic variant sets tau: with the FMU's defaults it is CabinRobot."""
    spec = {p.name: p.start for p in PneumaticCabinRobot.ports}
    assert spec["tau"] == 0.0 and spec["sigma_Pa"] == 0.0 and spec["rate_max"] >= 1.0
    tau = tomllib.loads((SCENARIO_DIR / "circle_pneumatic.toml").read_text())[
        "components"]["plant"]["parameters"]["tau"]
    assert tau > 0


@pytest.mark.parametrize("variant", VARIANTS)
def test_swapped_scenario_runs_with_the_port_contract_checked(variant):
    role, model = VARIANTS[variant]
    base = load_scenario(PAPER_CIRCLE, stop_time=STOP)
    with Simulation.load(variant, stop_time=STOP, keep_results=True) as sim:
        sc = sim.scenario
        models = {n: s.info.model_name for n, s in sc.components.items()}
        assert models == {**BASE_MODELS, role: model}
        assert sc.components[role].fmu == (FMU_DIR / f"{model}.fmu").resolve()
        # every connection of the paper circle resolved against the swapped component
        assert _connections(sc) == _connections(base) and len(sc.connections) == 42
        assert [u.name for u in sim.units] == list(BASE_MODELS)
        sim.run()
        res = sim.results()
    assert len(res["time"]) == int(round(STOP / 1e-3)) + 1
    for key, value in res.items():
        assert np.all(np.isfinite(value)), key
    assert np.linalg.norm(res["controller.e"][-1, :3]) < 5e-3  # m: still near the path


def test_one_line_plant_swap_at_the_fmu_defaults_equals_the_ideal_plant():
    """The literal one-line edit: CabinRobot.fmu -> PneumaticCabinRobot.fmu, nothing else."""
    text = PAPER_CIRCLE.read_text().replace('"../fmus/', f'"{FMU_DIR}/')
    swapped = text.replace("CabinRobot.fmu", "PneumaticCabinRobot.fmu")
    assert sum(x != y for x, y in zip(text.splitlines(), swapped.splitlines(),
                                      strict=True)) == 1
    runs = []
    for t in (text, swapped):
        with Simulation(check_scenario(t, stop_time=STOP), keep_results=True) as sim:
            sim.run()
            runs.append(sim.results())
    # the pneumatic plant adds one output, its noise-free pose, equal to Pa without noise
    assert runs[1].keys() - runs[0].keys() == {"plant.Pa_true"}
    assert runs[0].keys() <= runs[1].keys()
    np.testing.assert_array_equal(runs[1]["plant.Pa_true"], runs[0]["plant.Pa"])
    for key in runs[0]:
        np.testing.assert_array_equal(runs[1][key], runs[0][key], err_msg=key)


# --- (b) a component that lacks a port ------------------------------------------------------
def _robot_without(tmp_path: Path, missing: str) -> Path:
    """A modelDescription-only FMU with CabinRobot's variables except port ``missing``."""
    flat = flat_variables(CabinRobot)
    keep = [v for v in flat.values() if v.port != missing]
    variables = [dict(name=v.name, causality=v.causality, type=v.type, unit=v.physical_unit,
                      start=None if v.causality == "output" else v.start, deps=[])
                 for v in keep]
    return write_fake_fmu(tmp_path / "PartialRobot.fmu", "PartialRobot", variables)


def _with_plant(fmu: Path) -> str:
    text = PAPER_CIRCLE.read_text().replace('"../fmus/', f'"{FMU_DIR}/')
    return text.replace(f'"{FMU_DIR}/CabinRobot.fmu"', f'"{fmu}"')


def test_fmu_missing_a_port_is_rejected_naming_it(tmp_path):
    fake = _robot_without(tmp_path, "Pa_ddot")
    with pytest.raises(ScenarioError) as info:
        check_scenario(_with_plant(fake))
    problems = info.value.problems
    assert any("PartialRobot has no port plant.Pa_ddot" in p for p in problems), problems
    assert len(problems) == 1, problems  # the rest of the contract holds


def test_path_fmu_in_the_plant_slot_is_rejected_by_validate(tmp_path):
    scenario = tmp_path / "path_as_plant.toml"
    scenario.write_text(_with_plant(FMU_DIR / "Path.fmu"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario)
    text = str(info.value)
    for port in ("Pa", "Pa_dot", "Pa_ddot", "q", "qdot"):
        assert f"Path has no port plant.{port}" in text, port
    assert "[calibration]: plant plant.qdot[1..6] is required" in text
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", str(scenario)],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Path has no port plant.Pa_ddot" in proc.stderr


# --- (c) the swap-in components as FMUs -----------------------------------------------------
SWAP_IN = {"PneumaticCabinRobot": PneumaticCabinRobot, "BroydenController": BroydenController,
           "ModelBasedController": ModelBasedController}
H, N_STEPS = 1e-3, 300


def _conns(src, out, dst, inp, n):
    return [Connection(src, f"{out}[{i}]", dst, f"{inp}[{i}]") for i in range(1, n + 1)]


LOOP = (_conns("path", "Pd", "ctrl", "Pd", 5) + _conns("path", "Pd_dot", "ctrl", "Pd_dot", 5)
        + _conns("plant", "Pa", "ctrl", "Pa", 5) + _conns("plant", "Pa_dot", "ctrl", "Pa_dot", 5)
        + _conns("plant", "Pa_ddot", "ctrl", "Pa_ddot", 5) + _conns("plant", "q", "ctrl", "q", 6)
        + _conns("noise", "zeta", "ctrl", "zeta", 5) + _conns("ctrl", "qdot", "plant", "qdot", 6))
# the loop each swap-in component is tested in, with non-default parameters of every type
SETUPS = {
    "PneumaticCabinRobot": ({"plant": PneumaticCabinRobot, "ctrl": ZnnController},
                            {"plant": {"tau": 0.02, "sigma_Pa": 1e-4, "seed": 3,
                                       "rate_max": 0.5}}),
    "BroydenController": ({"plant": CabinRobot, "ctrl": BroydenController},
                          {"ctrl": {"dq_source": "measured", "gamma": 4.0, "dq_min": 1e-6}}),
    "ModelBasedController": ({"plant": PneumaticCabinRobot, "ctrl": ModelBasedController},
                             {"plant": {"tau": 0.005}, "ctrl": {"gamma": 6.0, "damping": 2e-3}}),
}


def _loop(name: str, make) -> Master:
    models, params = SETUPS[name]
    models = {"path": DesiredPath, "noise": Disturbance, **models}
    params = {"noise": {"kind": "sinusoidal"}, **params}
    units = [make(n, cls) for n, cls in models.items()]
    for u in units:
        p = dict(params.get(u.name, {}))
        if "sigma_Pa" in p:  # a vector parameter, element by element (flat names)
            sigma = p.pop("sigma_Pa")
            p.update({f"sigma_Pa[{i}]": sigma for i in range(1, 6)})
        u.setup(0.0, p)
    return Master(units, LOOP, 0.0, N_STEPS * H, H)


def _fmu(fmu_dir):
    return lambda n, cls: FmuUnit(n, fmu_dir / f"{cls.fmu_name}.fmu")


@pytest.mark.parametrize("name", SWAP_IN)
def test_swap_in_fmu_validates(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", SWAP_IN)
def test_swap_in_fmu_in_the_loop_equals_in_process_bitwise(python_fmu_dir, name):
    # the pythonfmu FMUs run the Python components themselves: bitwise (the native ones
    # are compared within 1e-9 in tests/unit/test_native_models.py)
    ref = _loop(name, lambda n, cls: InProcessUnit(n, cls))
    fmus = _loop(name, _fmu(python_fmu_dir))
    try:
        assert fmus.plan.order == ref.plan.order and fmus.plan.signals == ref.plan.signals
        ref.run()
        fmus.run()
    finally:
        for u in fmus.units:
            u.close()
    assert fmus.ticks_done == ref.ticks_done == N_STEPS + 1
    assert np.all(np.isfinite(fmus.results))
    np.testing.assert_array_equal(fmus.results, ref.results)
    assert name in {u.model_name for u in fmus.units}
    moved = fmus.signal("plant", [f"q[{i}]" for i in range(1, 7)])
    assert np.ptp(moved, axis=0).max() > 1e-5  # m: the loop drove the bellows


@pytest.mark.parametrize("name", SWAP_IN)
def test_swap_in_fmu_state_round_trip(fmu_dir, name):
    m = _loop(name, _fmu(fmu_dir))
    try:
        m.run(until_tick=150)
        states = [u.get_state() for u in m.units]
        blobs = [u.serialize_state(s) for u, s in zip(m.units, states, strict=True)]
        m.run(until_tick=N_STEPS)
        first = m.results[150:].copy()
        for restore in (states, blobs):  # the handle, then the bytes
            for u, s in zip(m.units, restore, strict=True):
                u.set_state(s)
            m.tick, m._evaluated = 150, False
            m.results[151:] = np.nan
            m.run(until_tick=N_STEPS)
            np.testing.assert_array_equal(m.results[150:], first)
    finally:
        for u in m.units:
            u.close()
