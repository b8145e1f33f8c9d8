"""Noisy scenarios are scored against the plant's true pose (``Pa_true``), through FMUs.

The plant's noise-free output ``Pa_true`` is what ``[tracking] actual`` names in the noisy
scenarios; the summary's RMSE must be the true pose's, not the measured one's, and the two
must differ by about the sensor noise (which this test sets).
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.run.metrics import pose_error_norms, rmse
from orchestrator.run.session import Simulation

STOP = 0.5  # s: the causal ZNN loses the noisy path only after about 2 s


@pytest.mark.parametrize("name", ["circle_noisy_causal"])
def test_noisy_scenario_scores_the_true_pose(name):
    with Simulation.load(name, stop_time=STOP, keep_results=True) as sim:
        sim.run()
        res, summary = sim.results(), sim.summary()
        kinds = {type(u).__name__ for u in sim.master.units}
    assert kinds == {"FmuUnit"}
    pd, pa, true = res["path.Pd"], res["plant.Pa"], res["plant.Pa_true"]
    ep_true, _ = pose_error_norms(pd - true)
    ep_meas, _ = pose_error_norms(pd - pa)
    assert summary["position_rmse_mm"] == pytest.approx(rmse(ep_true), rel=1e-12)
    # the measurement carries 0.1 mm per axis: its error norm is off by about sqrt(3) 0.1 mm
    noise_mm = np.linalg.norm(pa[:, :3] - true[:, :3], axis=1) * 1e3
    assert 0.1 < np.sqrt(np.mean(noise_mm**2)) < 0.25
    assert abs(rmse(ep_meas) - rmse(ep_true)) > 1e-3
