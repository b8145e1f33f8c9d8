"""MujocoCabinRobot: its physics against analytic facts and the constant-curvature model, its
native FMU against its Python twin, its state, and its calibration.

The physics runs through the native FMU (fmpy loads it; MuJoCo's library ships inside);
the twin (``components/mujoco_robot/component.py``) runs in-process on MuJoCo's Python
bindings. Both call the same MuJoCo library in the same order, so they are compared
bit for bit: any difference is a difference in the model or the call sequence.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("mujoco", reason="MuJoCo is an optional extra: pip install '.[mujoco]'")

from components import MujocoCabinRobot  # noqa: E402
from components.mujoco_robot.modes import modes  # noqa: E402
from components.robot.kinematics import ArmGeometry, forward  # noqa: E402
from orchestrator.cosim.calibration import calibrate_jacobian  # noqa: E402
from orchestrator.cosim.fmu_unit import FmuUnit  # noqa: E402
from orchestrator.cosim.units import InProcessUnit  # noqa: E402
from tests.native_equivalence import step_alone  # noqa: E402

H = 1e-3
DAMPED = {"kv": 250.0, "c_bend": 0.25, "c_axial": 2.5}
NAME = MujocoCabinRobot.fmu_name


def bellow_wave(k: int) -> dict[str, float]:
    """qdot (m/s) that moves each set-point +-10 mm at 0.5 Hz, phases 60 degrees apart."""
    w = 2 * np.pi * 0.5
    return {f"qdot[{j + 1}]": 0.01 * w * np.cos(w * k * H + j * np.pi / 3) for j in range(6)}


def record(fmu, params, steps, ports, inputs=bellow_wave):
    """{port: (steps + 1, width)} read at k H, k = 0..steps, driving ``inputs(k)``."""
    unit = FmuUnit("plant", fmu)
    try:
        unit.setup(0.0, params)
        vrs = {p: unit.vrs(unit.port_names(p)) for p in ports}
        qdot = unit.vrs(unit.port_names("qdot"))
        rows = {p: [] for p in ports}
        for k in range(steps + 1):
            for p in ports:
                rows[p].append(unit.get_real(vrs[p]).copy())
            values = inputs(k)
            unit.set_real(qdot, np.array([values[f"qdot[{j + 1}]"] for j in range(6)]))
            if k < steps:
                unit.do_step(k * H, H)
        return {p: np.array(v) for p, v in rows.items()}
    finally:
        unit.close()


@pytest.fixture(scope="module")
def fmu(fmu_dir):
    return fmu_dir / f"{NAME}.fmu"


# --- physics ---------------------------------------------------------------------------
def test_free_base_keeps_the_system_cm_and_turns(fmu):
    r = record(fmu, {"base": "free"}, 20000, ("cm", "r0", "base_quat"))
    drift = np.max(np.linalg.norm(r["cm"] - r["cm"][0], axis=1))
    assert drift < 1e-4, f"the system CM drifts {drift} m over 20 s"
    assert np.max(np.ptp(r["r0"], axis=0)) > 5e-4  # the base does move
    # a free base turns under the arm's motion (angular momentum is conserved, its
    # attitude is not): the constant-curvature plant's attitude-0 assumption does not hold
    turned = 2 * np.arccos(np.clip(np.abs(r["base_quat"][:, 0]), 0.0, 1.0))
    assert np.max(turned) > np.radians(1.0)


def test_translation_base_agrees_with_eq13(fmu):
    r = record(fmu, {"base": "translation"}, 20000, ("r0", "q", "base_quat"))
    geo = ArmGeometry()
    eq13 = np.array([forward(q, np.zeros(3), geo, jacobian=False).r0 for q in r["q"]])
    assert np.max(np.abs(r["r0"] - eq13)) < 1e-3
    assert np.max(np.ptp(r["r0"], axis=0)) > 2e-3  # a real displacement, not a still base
    np.testing.assert_array_equal(r["base_quat"], np.tile([1.0, 0, 0, 0], (len(r["q"]), 1)))


STATIC_POSES = [(0.2, 0.21, 0.19, 0.2, 0.21, 0.19), (0.19, 0.22, 0.18, 0.21, 0.19, 0.2),
                (0.16, 0.24, 0.2, 0.24, 0.18, 0.2)]


@pytest.mark.parametrize("q0", STATIC_POSES)
def test_static_tip_pose_approaches_the_cc_model(q0):
    """At rest, the tip relative to the (welded) base against the CC kinematics of the
    measured bellow lengths: within 6 mm at 10 discs, and closer with more discs."""
    errors = []
    for discs in (5, 10, 20):
        plant = MujocoCabinRobot()
        p = MujocoCabinRobot.make_params({"discs": discs, "base": "welded", "q0": q0})
        out = plant.outputs(0.0, plant.initial_state(p), {"qdot": np.zeros(6)}, p)
        np.testing.assert_allclose(out["q"], q0, atol=1e-9)  # settled onto q0
        kin = forward(out["q"], np.zeros(3), ArmGeometry(), jacobian=False)
        cc = np.r_[kin.Pa[:3] - kin.r0, kin.Pa[3:]]
        errors.append((np.linalg.norm(out["Pa_true"][:3] - cc[:3]),
                       np.linalg.norm(out["Pa_true"][3:] - cc[3:])))
    pos = [e[0] for e in errors]
    assert pos[1] < 6e-3
    assert pos[0] > pos[1] > pos[2]
    assert errors[0][1] > errors[2][1]


def test_modes_of_the_default_and_the_damped_arm():
    light, damped = modes()[0], modes(DAMPED)[0]
    assert 0.1 < light[1] < 0.2 and 2.0 < light[0] < 8.0
    assert damped[1] > 0.7


# --- the FMU against its twin, state ------------------------------------------------------
@settings(max_examples=4, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(discs=st.integers(2, 8), base=st.sampled_from(["free", "translation", "welded"]),
       kp=st.floats(3000.0, 20000.0), d=st.floats(0.03, 0.07), sigma=st.floats(0.0, 1e-3),
       seed=st.integers(0, 1000))
def test_native_fmu_equals_the_python_twin(fmu, discs, base, kp, d, sigma, seed):
    params = {"discs": discs, "base": base, "kp": kp, "d": d, "seed": seed,
              **{f"sigma_Pa[{i}]": sigma for i in range(1, 6)}}
    names, twin = step_alone(InProcessUnit("u", MujocoCabinRobot), params, bellow_wave,
                             150, H)
    names_c, native = step_alone(FmuUnit("u", fmu), params, bellow_wave, 150, H)
    assert names == names_c
    np.testing.assert_array_equal(native, twin)
    assert np.ptp(native[:, names.index("Pa[1]")]) > 0


def test_saved_state_repeats_the_run_bit_for_bit(fmu):
    unit = FmuUnit("p", fmu)
    other = FmuUnit("q", fmu)
    try:
        unit.setup(0.0, {"base": "free"})
        vrs, qdot = unit.vrs(unit.outputs()), unit.vrs(unit.port_names("qdot"))

        def steps(u, k0, n):
            rows = []
            for k in range(k0, k0 + n):
                v = bellow_wave(k)
                u.set_real(qdot, np.array([v[f"qdot[{j + 1}]"] for j in range(6)]))
                rows.append(u.get_real(vrs).copy())
                u.do_step(k * H, H)
            return np.array(rows)

        steps(unit, 0, 500)
        saved = unit.get_state()
        first = steps(unit, 500, 500)
        unit.set_state(saved)
        np.testing.assert_array_equal(steps(unit, 500, 500), first)
        other.setup(0.0, {"base": "free"})  # a second instance, from the bytes
        other.set_state(unit.serialize_state(saved))
        np.testing.assert_array_equal(steps(other, 500, 500), first)
    finally:
        unit.close()
        other.close()


@pytest.mark.parametrize(("params", "text"), [
    ({"discs": 1}, "discs = 1 is out of range: allowed integer 2 <= discs <= 20"),
    ({"base": "floating"}, "base = 'floating' must be one of ['free', 'translation', 'welded']"),
    ({"kp": -1.0}, "kp = -1.0 is out of range: allowed 0 < kp < inf N/m"),
    ({"q_min": 0.3}, "q_max = 0.28 is out of range: allowed q_min (0.3) < q_max < inf m"),
])
def test_fmu_and_twin_refuse_a_parameter_alike(fmu, params, text):
    p = MujocoCabinRobot.make_params(params)
    assert text in MujocoCabinRobot().check(p)
    unit = FmuUnit("p", fmu, logging_on=False)
    with pytest.raises(Exception) as exc:
        unit.setup(0.0, params)
    unit.close()
    assert text in str(exc.value)


def test_a_step_that_is_not_whole_physics_steps_is_an_error(fmu):
    unit = FmuUnit("p", fmu, logging_on=False)
    try:
        unit.setup(0.0, {"timestep": 1e-3})
        with pytest.raises(Exception) as exc:
            unit.do_step(0.0, 1.5e-3)
        assert "is not a whole number of timestep = 0.001 s" in str(exc.value)
    finally:
        unit.close()


# --- calibration on a dynamic plant -----------------------------------------------------------
def test_one_step_is_not_the_static_jacobian_and_settling_gives_it(fmu):
    unit = FmuUnit("p", fmu)
    try:
        unit.setup(0.0, DAMPED)
        static = calibrate_jacobian(unit, 0.0, H, 1e-4, settle=3.0)
        one_step = calibrate_jacobian(unit, 0.0, H, 1e-4)
        settled = calibrate_jacobian(unit, 0.0, H, 1e-4, settle=0.3)
    finally:
        unit.close()
    rel = lambda J: np.linalg.norm(J - static) / np.linalg.norm(static)  # noqa: E731
    assert rel(one_step) > 0.1
    assert rel(settled) < 0.01


# --- the scenarios, end to end: tracking and the 3D scene in both files ---------------------
def test_cli_tracks_the_damped_arm_and_draws_bellows_discs_and_base(tmp_path):
    import json
    import subprocess
    import sys

    import rerun as rr
    from mcap_protobuf.decoder import DecoderFactory

    from orchestrator.run.sinks.mcap_read import read_mcap

    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run",
                           "mujoco_circle_damped_causal", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["samples"] == 20001
    assert summary["position_rmse_mm"] <= 0.2
    assert "MujocoCabinRobot" in (out / "scenario.toml").read_text()
    chunks = rr.chunk.RrdReader(out / "run.rrd").stream().to_chunks()
    entities = {c.entity_path for c in chunks}
    assert {"/world/bellows", "/world/discs", "/world/base"} <= entities
    bellows = next(c.to_record_batch() for c in chunks
                   if c.entity_path == "/world/bellows" and not c.is_static)
    strips = bellows.column("LineStrips3D:strips").to_pylist()[0]
    assert len(strips) == 6 and all(len(s) == 11 for s in strips)
    dec = DecoderFactory()
    ids = set()
    for schema, ch, msg in read_mcap(out / "run.mcap"):
        if ch.topic == "/scene":
            ids |= {e.id for e in dec.decoder_for("protobuf", schema)(msg.data).entities}
    assert {"arm", "bellows", "discs"} <= ids


def test_the_paper_formulation_on_the_dynamic_plant_is_refused_with_the_reason(fmu_dir,
                                                                               tmp_path):
    from orchestrator.cosim.scenario import ScenarioError, load_scenario

    scenario = tmp_path / "paper_on_mujoco.toml"
    scenario.write_text(f"""
[simulation]
stop = 1.0
step = 0.001
[components.plant]
fmu = "{fmu_dir / 'MujocoCabinRobot.fmu'}"
[components.path]
fmu = "{fmu_dir / 'Path.fmu'}"
[components.controller]
fmu = "{fmu_dir / 'ZnnController.fmu'}"
[connections]
"path.Pd" = "controller.Pd"
"path.Pd_dot" = "controller.Pd_dot"
"plant.Pa" = "controller.Pa"
"plant.Pa_dot" = "controller.Pa_dot"
"plant.Pa_ddot" = "controller.Pa_ddot"
"controller.qdot" = "plant.qdot"
""")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(scenario)
    text = str(exc.value)
    for port in ("Pa_dot", "Pa_ddot"):
        assert f"MujocoCabinRobot has no port plant.{port}: a dynamic arm" in text
    assert "use CausalZnnController" in text


# --- without the optional extra -----------------------------------------------------------------
HIDE_MUJOCO = "import sys; sys.modules['mujoco'] = None; from orchestrator.cli import main; "


@pytest.mark.parametrize(("args", "rc", "text"), [
    (["run", "mujoco_circle_damped_causal", "--stop-time", "0.01"], 2,
     "error: MujocoCabinRobot needs MuJoCo: pip install 'znn-cosim[mujoco]'"),
    (["build", "--no-python"], 0,
     "MujocoCabinRobot: skipped: MujocoCabinRobot needs MuJoCo: pip install 'znn-cosim[mujoco]'"),
])
def test_without_mujoco_build_and_run_say_what_to_install(tmp_path, args, rc, text,
                                                          project_fmus):
    import subprocess
    import sys

    from components.fmu.build import ensure_built
    from tests.conftest import copy_builds

    if args[0] == "run":
        args = [*args, "--out", str(tmp_path / "run")]
    else:  # the other models' builds copied in: only MujocoCabinRobot's is in question
        ensure_built(out_dir=project_fmus / "fmi3", flavour="fmi3")
        copy_builds(project_fmus, tmp_path / "fmus", ("", "fmi3"))
        for fmu in (tmp_path / "fmus").rglob("MujocoCabinRobot.*"):
            fmu.unlink()
        args = [*args, "--out", str(tmp_path / "fmus")]
    code = HIDE_MUJOCO + f"raise SystemExit(main({args!r}))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == rc, proc.stdout + proc.stderr
    assert text in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    if args[0] == "run":
        assert not (tmp_path / "run").exists()  # nothing ran
    else:
        built = {p.name for p in (tmp_path / "fmus").glob("*.fmu")}
        assert "CabinRobot.fmu" in built and "MujocoCabinRobot.fmu" not in built


def test_rebuild_from_the_fmus_own_sources(fmu, tmp_path):
    """The README's rebuild: the FMU's sources/ and the wheel's headers, linked against the
    library the FMU ships; the rebuilt binary steps exactly as the original."""
    import shutil
    import subprocess

    from components.fmu.native.build import Extras, compile_command, compiler, host_platform
    from components.mujoco_robot import library
    from tests.native_equivalence import unzipped

    original = unzipped(fmu, tmp_path / "original")
    folder = tmp_path / "rebuilt"
    shutil.copytree(original, folder)
    plat = host_platform()
    so = folder / "binaries" / plat / f"{NAME}.so"
    shipped = next((folder / "binaries" / plat).glob("libmujoco.so.*"))
    so.unlink()
    extra = Extras(include_dirs=(library.include_dir(),), libraries=(shipped,))
    subprocess.run(compile_command(compiler(plat), NAME, plat, so, extra),
                   cwd=folder / "sources", check=True, capture_output=True)
    rebuilt = step_alone(FmuUnit("r", folder), {}, bellow_wave, 200, H)
    first = step_alone(FmuUnit("o", original), {}, bellow_wave, 200, H)
    np.testing.assert_array_equal(rebuilt[1], first[1])
    assert np.ptp(rebuilt[1]) > 0
