"""The Python API on the bundled scenario, through the FMUs and in-process.

Topology (scenarios/paper_circle.toml)::

    path  --Pd, Pd_dot--> controller --qdot--> plant
    noise --zeta--------> controller <--Pa, Pa_dot, Pa_ddot, q-- plant
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.run.session import Simulation

STOP = 1.0  # s


@pytest.fixture(scope="module")
def both():
    runs = {}
    for inprocess in (False, True):
        with Simulation.load("paper_circle", stop_time=STOP, inprocess=inprocess,
                             keep_results=True) as sim:
            sim.run()
            runs[inprocess] = (sim.results(), sim.summary(), sim.calibrated_J0)
    return runs


def test_fmu_cosimulation_matches_in_process(both):
    (fmu, s_fmu, j_fmu), (inp, s_inp, j_inp) = both[False], both[True]
    assert fmu.keys() == inp.keys()
    np.testing.assert_allclose(j_fmu, j_inp, rtol=0, atol=1e-12)  # same calibration
    for key in fmu:
        np.testing.assert_allclose(fmu[key], inp[key], rtol=0, atol=1e-9, err_msg=key)
    assert s_fmu["position_rmse_mm"] == pytest.approx(s_inp["position_rmse_mm"], rel=1e-9)


def test_results_are_keyed_by_component_port(both):
    res = both[False][0]
    n = int(round(STOP / 1e-3)) + 1
    assert res["time"].shape == (n,) and res["time"][-1] == pytest.approx(STOP)
    assert res["plant.Pa"].shape == (n, 5)
    assert res["controller.J"].shape == (n, 30)
    assert res["plant.saturated"].shape == (n,)
    # e is Pd - Pa at every tick (the controller sees the values the master recorded)
    np.testing.assert_allclose(res["controller.e"], res["path.Pd"] - res["plant.Pa"],
                               rtol=0, atol=1e-15)


def test_step_by_step_equals_a_whole_run(both):
    whole = both[False][0]
    with Simulation.load("paper_circle", stop_time=STOP, keep_results=True) as sim:
        for _ in range(10):
            sim.step()
        assert sim.time == pytest.approx(0.01)
        sim.run_until(0.5)
        assert sim.time == pytest.approx(0.5)
        np.testing.assert_array_equal(sim.get("plant.Pa"), whole["plant.Pa"][500])
        assert sim.get("plant.Pa[3]") == whole["plant.Pa"][500, 2]
        assert sim.get("controller.activation") == "psaf"
        assert sim.get("noise.seed") == 0
        sim.run()
        np.testing.assert_array_equal(sim.results()["plant.q"], whole["plant.q"])


def test_results_without_copies_are_the_same_values_read_only():
    """``results(copy=False)`` (what a sweep's metrics read) gives every port bit for bit as
    ``results()``, and a view of the history cannot be written through."""
    with Simulation.load("paper_circle", stop_time=0.05, keep_results=True) as sim:
        sim.run()
        copied, viewed = sim.results(), sim.results(copy=False)
    assert copied.keys() == viewed.keys()
    for key, v in copied.items():
        assert v.dtype == viewed[key].dtype and v.shape == viewed[key].shape, key
        assert v.tobytes() == viewed[key].tobytes(), key
    with pytest.raises(ValueError, match="read-only"):
        viewed["plant.Pa"][0, 0] = 1.0
    copied["plant.Pa"][0, 0] = 1.0  # a copy: the history is untouched
    assert viewed["plant.Pa"][0, 0] != 1.0


def test_a_finished_run_is_freed_without_the_garbage_collector():
    """No reference cycle holds a simulation or its master: a sweep worker's next run
    reuses the last run's history pages only if they are freed when it ends."""
    import gc
    import weakref

    gc.disable()
    try:
        with Simulation.load("paper_circle", stop_time=0.05, keep_results=True) as sim:
            sim.run()
            assert sim.summary()["samples"] == 51
        refs = [weakref.ref(sim), weakref.ref(sim.master)]
        del sim
        assert [r() for r in refs] == [None, None]
    finally:
        gc.enable()


def test_set_an_unconnected_input_changes_the_run():
    with Simulation.load("paper_circle", stop_time=0.2, keep_results=True) as sim:
        sim.set("plant.attitude", [0.0, 0.0, 0.05])  # rad, base yaw
        sim.run()
        np.testing.assert_array_equal(sim.get("plant.attitude"), [0.0, 0.0, 0.05])
        tilted = sim.results()["plant.r0"]
    with Simulation.load("paper_circle", stop_time=0.2, keep_results=True) as sim:
        sim.run()
        straight = sim.results()["plant.r0"]
    assert np.abs(tilted - straight).max() > 1e-5  # m


def test_overrides_reach_the_components():
    with Simulation.load("paper_circle", {"controller.activation": "laf",
                                          "controller.gamma": 3}, stop_time=0.05) as sim:
        assert sim.get("controller.activation") == "laf"
        assert sim.get("controller.gamma") == 3.0


@pytest.mark.parametrize("writer", ["fork", "in-process"])
@pytest.mark.parametrize("fails_at", ["open", "write", "close"])
def test_a_failing_sink_marks_the_run_failed(tmp_path, monkeypatch, fails_at, writer):
    """Not only FMU errors: any exception of a sink (opening, writing, closing; in the
    writer process or not) is raised as itself, and summary.json says status "error"."""
    import json

    from orchestrator.run import runner

    class FullDisk:
        def open(self, info):
            if fails_at == "open":
                raise OSError("disk full")

        def write(self, first, block):
            if fails_at == "write":
                raise OSError("disk full")

        def close(self, error):
            (tmp_path / "closed_with").write_text(repr(error))
            if fails_at == "close":
                raise OSError("disk full")

    monkeypatch.setattr(runner.SinkSpec, "make", lambda spec: [FullDisk()])
    with Simulation.load("paper_circle", stop_time=0.5, inprocess=True) as sim:
        with pytest.raises(OSError, match="disk full"):
            runner.execute(sim, tmp_path, writer=writer)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "error" and "OSError: disk full" in summary["error"]
    assert summary["writer"] == writer
    closed_with = tmp_path / "closed_with"
    if fails_at == "open":  # a sink that failed to open is not closed
        assert not closed_with.exists()
    else:  # a failed write: closed with that error; a failed close: closed as a good run
        assert closed_with.read_text() == ("None" if fails_at == "close"
                                           else repr("OSError: disk full"))


def test_a_users_fmu_under_one_of_our_names_is_never_overwritten(tmp_path):
    from components import CabinRobot
    from components.fmu.build import build_fmu
    from tests.fake_fmus import vector, write_fake_fmu

    theirs = write_fake_fmu(tmp_path / "CabinRobot.fmu", "CabinRobot",
                            vector("Pa", 5, "output", "m"))
    before = theirs.read_bytes()
    assert build_fmu(CabinRobot, tmp_path) == theirs
    assert theirs.read_bytes() == before


def test_without_keep_results_the_summary_streams_and_results_says_how(both):
    """No history kept: results() names the option; the running summary (block sums)
    matches the summary of the kept history to rounding."""
    from orchestrator.cosim.master import HistoryNotKept
    from orchestrator.run.metrics import summarize

    with Simulation.load("paper_circle", stop_time=STOP) as sim:
        sim.run()
        with pytest.raises(HistoryNotKept, match="keep_results=True"):
            sim.results()
        streamed = sim.summary()
        assert len(sim.master._buf) <= sim.master.flush_every + 1
    kept = summarize(both[False][0])
    assert streamed.keys() == kept.keys() and streamed["samples"] == int(STOP / 1e-3) + 1
    signals = kept.pop("signals")
    for key, value in kept.items():
        assert streamed[key] == pytest.approx(value, rel=1e-12, abs=0), key
    # min, max and final are exact whatever the blocks
    assert streamed["signals"] == signals and len(signals) == len(both[False][0]) - 1
