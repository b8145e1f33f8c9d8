"""End-to-end: ``znn-cosim compare --quick`` writes the table, plot and discussion, one row
per case, with the README's verdicts following from compare.json."""

from __future__ import annotations

import csv
import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.cosim.scenario import load_scenario
from orchestrator.studies import compare
from orchestrator.studies.sweep import Case, CaseResult

ROOT = Path(__file__).resolve().parents[2]
FILES = ("README.md", "compare.md", "compare.csv", "compare.json", "compare.png")


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("compare") / "out"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "compare", "--quick",
                           "--out", str(out), "-q"], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert f"{len(grid())} grid runs:" in proc.stdout
    return out


def grid():
    """Every combination but the pairs that cannot be wired: the paper ZNN needs a Pa_dot
    that the MuJoCo plant does not have."""
    every = set(itertools.product(compare.PATHS, compare.DISTURBANCES, compare.PLANTS,
                                  compare.CONTROLLERS))
    unwired = {(p, c) for p, c in itertools.product(compare.PLANTS, compare.CONTROLLERS)
               if compare.PLANTS[p][1] == "MujocoCabinRobot"
               and compare.CONTROLLERS[c][1] == "ZnnController"}
    assert set(compare.unwired_pairs()) == {("MujocoCabinRobot", "ZnnController")}
    return {k for k in every if (k[2], k[3]) not in unwired}


def test_compare_writes_every_file_with_one_row_per_case(quick):
    for name in FILES:
        assert (quick / name).stat().st_size > 0, name
    png = (quick / "compare.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) < 200_000
    rows = json.loads((quick / "compare.json").read_text())
    keys = [(r["path"], r["disturbance"], r["plant"], r["controller"]) for r in rows]
    assert len(keys) == len(set(keys)) == len(grid()) and set(keys) == grid()
    assert len({r["case"] for r in rows}) == len(rows)
    with (quick / "compare.csv").open() as f:
        assert [r["case"] for r in csv.DictReader(f)] == [r["case"] for r in rows]
    table = [ln for ln in (quick / "compare.md").read_text().splitlines()
             if ln.startswith("| ") and not ln.startswith("| path")]
    assert len(table) == len(rows)
    n = int(round(compare.QUICK_STOP_S / 1e-3)) + 1
    for r in rows:
        assert r["status"] in ("tracks", "diverged", "failed"), r
        if r["status"] == "failed":
            assert r["message"], r
            continue
        assert r["samples"] == n and r["message"] is None, r
        assert (r["status"] == "tracks") == (r["position_max_mm"] <= compare.LOST_MM), r
        assert r["position_rmse_mm"] > 0 and r["orientation_rmse_rad"] > 0
        assert 100 < r["bellow_min_mm"] <= r["bellow_max_mm"] < 300
        assert (r["lost_at_s"] is None) == (r["status"] == "tracks")


def test_swapped_scenarios_are_written_and_valid(quick):
    files = sorted((quick / "scenarios").glob("*.toml"))
    fmus = {(p[1], c[1]) for p in compare.PLANTS.values() for c in compare.CONTROLLERS.values()}
    fmus -= {("MujocoCabinRobot", "ZnnController")}
    assert len(files) == len(compare.PATHS) * len(fmus) == 28
    mj = load_scenario(quick / "scenarios" / "circle-MujocoCabinRobot-BroydenController.toml")
    assert mj.calibration["settle"] == compare.grid.MUJOCO_SETTLE_QUICK_S > 0
    assert not any(c.output.startswith("Pa_d") for c in mj.connections)
    rows = json.loads((quick / "compare.json").read_text())
    assert {(quick / r["scenario"]).resolve() for r in rows} == {f.resolve() for f in files}
    sc = load_scenario(quick / "scenarios" / "clover-PneumaticCabinRobot-BroydenController.toml",
                       {"plant.tau": 0.02, "controller.dq_source": "measured"})
    assert sc.components["plant"].info.model_name == "PneumaticCabinRobot"
    assert sc.components["controller"].info.model_name == "BroydenController"
    assert sc.components["path"].parameters["shape"] == "clover"
    causal = load_scenario(quick / "scenarios" / "circle-CabinRobot-CausalZnnController.toml")
    into = [c.input for c in causal.connections if c.target == "controller"]
    assert "q[6]" in into and "Pa[5]" in into
    assert not any(c.output.startswith("Pa_d") for c in causal.connections)


def _expected_verdicts(rows) -> list[str]:
    """The verdict lines, derived here from compare.json independently of compare.py."""
    lines = []
    for path, dist, plant in itertools.product(compare.PATHS, compare.DISTURBANCES,
                                               compare.PLANTS):
        group = [r for r in rows if (r["path"], r["disturbance"], r["plant"]) ==
                 (path, dist, plant)]
        label = {r["case"]: compare.CONTROLLERS[r["controller"]][0] for r in group}
        ok = [r for r in group if r["status"] == "tracks"]
        best = min(ok, key=lambda r: r["position_rmse_mm"], default=None)
        best_text = (f"best: {label[best['case']]}, {best['position_rmse_mm']:.3g} mm" if best
                     else "best: none tracks")

        def names(status, group=group, label=label):
            return ", ".join(sorted(label[r["case"]] for r in group
                                    if r["status"] == status)) or "none"

        lines.append(f"- {path}, disturbance {dist}, plant {compare.PLANTS[plant][0]}: "
                     f"{best_text}; diverged: {names('diverged')}; failed: {names('failed')}")
    return lines


def test_readme_verdicts_follow_from_the_json(quick):
    rows = json.loads((quick / "compare.json").read_text())
    text = (quick / "README.md").read_text()
    assert "Quick run" in text and "smoke test" in text
    got = [ln for ln in text.splitlines() if ln.startswith("- ") and ", disturbance " in ln
           and ", plant " in ln]
    assert got == _expected_verdicts(rows)
    counts = {s: sum(r["status"] == s for r in rows) for s in ("tracks", "diverged", "failed")}
    assert (f"Counts: {counts['tracks']} tracks, {counts['diverged']} diverged, "
            f"{counts['failed']} failed.") in text
    assert "![position RMSE](compare.png)" in text


def test_causal_studies_are_written_and_described(quick):
    """The lag sweep and the filter study: one row per setting; the README's target and
    lag-limit sentences follow from the JSON."""
    lag = json.loads((quick / "lag_sweep.json").read_text())
    assert [r["tau_s"] for r in lag] == list(compare.grid.LAG_SWEEP_S)
    filt = json.loads((quick / "filter.json").read_text())
    settings = {(r["sigma_Pa"], r["seed"], r["filter_cutoff_hz"], r["filter_order"])
                for r in filt}
    assert len(settings) == len(filt) == sum(
        len(seeds) for seeds in compare.grid.NOISE_LEVELS.values()) * len(compare.grid.FILTERS)
    assert len(compare.grid.NOISE_LEVELS[1e-4]) >= 2
    text = (quick / "README.md").read_text()
    for name in ("lag_sweep.md", "filter.md"):
        assert (quick / name).stat().st_size > 0
    target = next(r for r in json.loads((quick / "compare.json").read_text())
                  if (r["path"], r["disturbance"], r["plant"], r["controller"])
                  == ("circle", "none", "lag", "causal_psaf"))
    met = target["status"] == "tracks" and target["position_rmse_mm"] <= 0.15
    assert f"{target['position_rmse_mm']:.4g} mm, {'met' if met else 'NOT met'}." in text
    ran = [r for r in lag if r["status"] != "failed"]
    largest = max(r["tau_s"] for r in ran if r["status"] == "tracks")
    assert f"up to {largest * 1e3:g} ms" in text or \
        f"the largest lag at which it tracks is {largest * 1e3:g} ms" in text


def test_both_formulations_under_ecospy(quick):
    """Recorded when ecospy is installed (it is in the test extra): the causal circle tracks
    like ours, the paper formulation loses the path."""
    path = quick / "ecospy.json"
    if not path.exists():
        pytest.skip("ecospy is not installed")
    rows = {r["scenario"]: r for r in json.loads(path.read_text())}
    causal, paper = rows["paper_circle_causal"], rows["paper_circle"]
    assert causal["ecospy_lost_at_s"] is None
    assert causal["ecospy_position_rmse_mm"] == pytest.approx(
        causal["ours_position_rmse_mm"], rel=0.10)
    assert paper["ecospy_lost_at_s"] is not None and paper["ours_position_rmse_mm"] < 1.0
    assert f"diverges: error > {compare.LOST_MM:g} mm from t = " in \
        (quick / "README.md").read_text()


def test_failed_and_diverged_runs_stay_in_the_table(tmp_path):
    """A run that raised is a ``failed`` row with its message; the verdicts name it."""
    case = Case("circle-none-lag-broyden", "x.toml", {"plant.tau": 0.02},
                swept={"path": "circle", "disturbance": "none", "plant": "lag",
                       "controller": "broyden"})
    failed = CaseResult(case, "error", "UnitError: plant: fmi2DoStep returned fmi2Error\n"
                        "traceback", {}, {}, 0.5)
    diverged = CaseResult(
        Case("circle-none-lag-znn_psaf", "x.toml", swept={
            "path": "circle", "disturbance": "none", "plant": "lag",
            "controller": "znn_psaf"}),
        "ok", None, {"position_rmse_mm": 56.6, "position_max_mm": 94.9, "lost_at_s": 3.2,
                     "samples": 20001}, {}, 9.0)
    rows = compare.rows_of([failed, diverged], tmp_path)
    assert [r["status"] for r in rows] == ["failed", "diverged"]
    assert rows[0]["position_rmse_mm"] is None
    assert rows[0]["message"] == "UnitError: plant: fmi2DoStep returned fmi2Error"
    assert rows[0]["set"] == "plant.tau=0.02"
    line = compare.verdict_line(rows, "circle", "none", "lag")
    assert line == ("- circle, disturbance none, plant lag 20 ms: best: none tracks; "
                    "diverged: ZNN PSAF; failed: Broyden")
    assert "| failed | n/a |" in compare.markdown_table(rows)


def test_compare_has_help():
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "compare", "--help"],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    for option in ("--out", "--quick", "--workers", "--inprocess"):
        assert option in proc.stdout


def test_damping_study_is_written_with_its_boundaries(quick):
    """With MuJoCo installed the quick compare runs the damping study's smoke cases: one
    row per (controller, zeta, sigma), the table lists each, and the boundaries follow
    from the rows."""
    pytest.importorskip("mujoco")
    damping = compare.damping
    rows = json.loads((quick / "damping.json").read_text())
    want = {(c, None, s) for c in damping.CONTROLLERS for s in damping.QUICK_NOISE}
    want |= {(c, z, s) for c, (_, mj, _) in damping.CONTROLLERS.items() if mj
             for z in damping.QUICK_RATIOS for s in damping.QUICK_NOISE}
    assert {(r["controller"], r["zeta"], r["sigma_Pa"]) for r in rows} == want
    assert len(rows) == len(want)
    for r in rows:
        if r["zeta"] is not None:
            assert abs(r["zeta_reached"] / r["zeta"] - 1) <= 0.01
    bounds = json.loads((quick / "damping_boundaries.json").read_text())
    for ctrl in ("causal", "kalman"):
        for s in damping.QUICK_NOISE:
            r = next(x for x in rows if (x["controller"], x["zeta"], x["sigma_Pa"])
                     == (ctrl, damping.QUICK_RATIOS[0], s))
            got = bounds[ctrl][f"{s:g}"]["tracks_from_zeta"]
            assert (got == damping.QUICK_RATIOS[0]) == (r["status"] == "tracks")
    text = (quick / "damping.md").read_text()
    assert "Quick run" in text and "![RMSE over damping and noise](damping.png)" in text
    assert (quick / "damping.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
