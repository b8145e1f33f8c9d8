"""A standard FMI master (ecospy, the C++ Ecos engine) drives our FMUs through the causal
scenario exactly as the scenario file wires it, and tracks like our own master.

ecospy's fixed-step algorithm hands every unit the values of the previous communication
point (no feedthrough ordering), so this is the Jacobi case the causal formulation is for.
STOP: 2 s of the 20 s circle (the full circle takes about 40 s per master here) keeps each
test near 10 s and is five times the 0.4 s at which the paper formulation diverges under
ecospy. The helpers are the compare study's (``orchestrator.studies.compare.foreign``).
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.run.session import summarize
from orchestrator.studies.compare.foreign import load_ecospy, ours, run_ecospy

STOP = 2.0  # s


@pytest.fixture(scope="module")
def ecospy():
    module = load_ecospy()
    if module is None:
        pytest.skip("ecospy or tbb (libtbb.so.12) is not installed: pip install '.[test]'")
    return module


@pytest.mark.parametrize("name", ["paper_circle_causal", "paper_clover_causal"])
def test_causal_paths_under_ecospy_track_like_our_master(ecospy, name):
    sc, mine, J0 = ours(name, STOP)
    res = run_ecospy(sc, J0, ecospy)
    theirs = summarize(res)
    assert len(res["time"]) == mine["samples"]
    assert np.all(np.isfinite(res["plant.Pa"]))
    assert theirs["position_rmse_mm"] == pytest.approx(mine["position_rmse_mm"], rel=0.10)


def test_paper_formulation_under_ecospy_does_not_track(ecospy):
    """The counterpart: Eq. 26 fed with the plant's Pa_dot for the same tick's qdot needs
    feedthrough ordering, which ecospy does not do (it diverges near t = 0.4 s)."""
    sc, mine, J0 = ours("paper_circle", STOP)
    theirs = summarize(run_ecospy(sc, J0, ecospy))
    assert mine["position_rmse_mm"] < 1.0
    assert not theirs["position_rmse_mm"] < 10 * mine["position_rmse_mm"]  # NaN: no tracking
