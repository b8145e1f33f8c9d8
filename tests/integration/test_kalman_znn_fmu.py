"""KalmanZnnController through its native FMU on the pneumatic plant: the noise target over
seeds chosen by a rule, and no regression on the ideal plant and the 20 ms bellow lag.

Targets (the issue's): true-pose position RMSE <= 0.5 mm over the 20 s circle at
sigma_Pa = 0.1 mm / 0.1 mrad for every seed tried; <= 0.1 mm without noise; <= 0.15 mm with
a 20 ms bellow lag. The seeds are the first four bytes of SHA-256("circle_noisy/<i>") for
i = 0..4, so nobody picked them.
"""

from __future__ import annotations

import hashlib

import pytest

from orchestrator.run.session import Simulation

SEEDS = [int.from_bytes(hashlib.sha256(f"circle_noisy/{i}".encode()).digest()[:4], "big")
         >> 1 for i in range(5)]  # >> 1: the seed parameter is a signed 32-bit Integer
NO_NOISE = {"plant.sigma_Pa": [0.0] * 5}


def run(overrides):
    with Simulation.load("circle_noisy", overrides=overrides) as sim:
        sim.run()
        kinds = {type(u).__name__ for u in sim.master.units}
        return sim.summary(), kinds


@pytest.mark.parametrize("seed", SEEDS)
def test_noisy_circle_true_pose_within_half_a_mm(seed):
    summary, kinds = run({"plant.seed": seed})
    assert kinds == {"FmuUnit"}
    assert summary["samples"] == 20001
    assert summary["position_rmse_mm"] <= 0.5, (seed, summary["position_rmse_mm"])


def test_ideal_circle_within_a_tenth_of_a_mm():
    summary, _ = run(NO_NOISE)
    assert summary["position_rmse_mm"] <= 0.1


def test_bellow_lag_within_0_15_mm():
    summary, _ = run({**NO_NOISE, "plant.tau": 0.02})
    assert summary["position_rmse_mm"] <= 0.15


def test_the_causal_znn_fails_where_this_one_tracks():
    """The same plant and seed with CausalZnnController (its scenario): the target is not
    met, so the test above measures the estimator, not an easy plant."""
    with Simulation.load("circle_noisy_causal", overrides={"plant.seed": SEEDS[0]}) as sim:
        sim.run()
        assert sim.summary()["position_rmse_mm"] > 0.5
