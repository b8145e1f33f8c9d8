"""Tier 1 (integration in-process): path -> ZNN -> plant, with the disturbance wired in,
stepped by the lockstep master on the paper's circle (gamma = 5, h = 1 ms).

The run is shortened to a few seconds of sim time for CI; the full 20 s RMSE is a
benchmark, not a test.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from components import CabinRobot, ZnnController
from orchestrator.cosim.master import Master
from tests.paper_loop import paper_loop

GAMMA, H, T_END = 5.0, 1e-3, 4.0


def build(activation: str, stop: float, gamma: float = GAMMA, h: float = H) -> Master:
    return paper_loop(stop, h, params={"controller": {"activation": activation,
                                                      "gamma": gamma}})


@functools.cache
def run(activation: str, stop: float = T_END) -> Master:
    m = build(activation, stop)
    m.run()
    return m


def errors(m: Master):
    e = m.signal("controller", [f"e[{i}]" for i in range(1, 6)])
    return np.linalg.norm(e[:, :3], axis=1), np.linalg.norm(e[:, 3:], axis=1)


def window(x: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return x[int(round(t0 / H)):int(round(t1 / H)) + 1]


def initial_slope(activation: str) -> float:
    """F'(0): 1 for LAF; xi / (2 tanh(xi/2)) for PSAF (its sigmoid branch is
    tanh(xi x/2)/tanh(xi/2)). All initial errors are ~1e-3, deep in the linear range."""
    xi = ZnnController.default_params()["xi"]
    return 1.0 if activation == "laf" else xi / (2 * np.tanh(xi / 2))


@pytest.mark.parametrize("activation", ["laf", "psaf"])
def test_error_shrinks_by_orders_of_magnitude(activation):
    ep, eo = errors(run(activation))
    start_p, start_o = window(ep, 0, H).max(), window(eo, 0, H).max()
    assert start_p > 1e-4 and start_o > 1e-4  # FK(q0) is ~1.5 mm / 1e-3 rad off Pd(0)
    for t0, t1 in ((2.0, 3.0), (3.0, T_END)):
        assert window(ep, t0, t1).max() < 1e-2 * start_p, (t0, t1)
        assert window(eo, t0, t1).max() < 1e-2 * start_o, (t0, t1)
    # bounded: never above where it started
    assert ep.max() <= start_p * (1 + 1e-9) and eo.max() <= start_o * (1 + 1e-9)


@pytest.mark.parametrize("activation", ["laf", "psaf"])
def test_initial_decay_follows_the_znn_design_formula(activation):
    """e_dot = -gamma F(e) (Eq. 19) with an accurate J(0): e(t) = e(0) exp(-gamma F'(0) t)
    while J stays accurate (the first tenths of a second)."""
    ep, eo = errors(run(activation))
    rate = GAMMA * initial_slope(activation)
    for t in (0.05, 0.1, 0.2):
        k = int(round(t / H))
        assert ep[k] / ep[0] == pytest.approx(np.exp(-rate * t), rel=0.05), t
        assert eo[k] / eo[0] == pytest.approx(np.exp(-rate * t), rel=0.05), t


@pytest.mark.parametrize("activation", ["laf", "psaf"])
def test_bellows_stay_within_limits(activation):
    m = run(activation)
    q = m.signal("plant", [f"q[{i}]" for i in range(1, 7)])
    p = CabinRobot.default_params()
    assert q.min() >= p["q_min"] and q.max() <= p["q_max"]
    # and the saturating clip never engaged
    assert np.all(m.signal("plant", ["saturated"]) == 0)
    assert np.all(np.isfinite(m.results[: m.ticks_done]))


def test_run_is_deterministic():
    a = run("psaf")
    b = build("psaf", 1.0)
    b.run()
    n = b.ticks_done
    assert n == int(round(1.0 / H)) + 1
    np.testing.assert_array_equal(b.results[:n], a.results[:n])
