"""The tracking figures (orchestrator/run/metrics.py) on hand-made results with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.run.metrics import (
    RunningSummary,
    find_port,
    rmse,
    row_norms,
    summarize,
    transient_figures,
)


def _results(n=5, h=1.0):
    t = np.arange(n) * h
    pd = np.zeros((n, 5))
    pa = np.zeros((n, 5))
    pa[:, 0] = 1e-3 * np.arange(1, n + 1)     # position error k mm at tick k-1
    pa[:, 3], pa[:, 4] = 0.3, 0.4             # orientation error 0.5 rad throughout
    q = np.full((n, 6), 0.2)
    q[-1, 2] = 0.25
    return {"time": t, "path.Pd": pd, "plant.Pa": pa, "plant.q": q,
            "plant.saturated": np.array([0, 1, 1, 0, 0][:n], float)}


def test_rmse_is_root_mean_square():
    assert rmse(np.array([3.0, 4.0])) == pytest.approx(math.sqrt(12.5))
    assert rmse(np.array([2.0, -2.0, 2.0])) == 2.0


def test_find_port_matches_the_port_not_a_suffix_of_it():
    res = {"time": np.zeros(1), "plant.Pa_dot": np.ones(1), "plant.Pa": np.zeros(1)}
    assert find_port(res, "Pa") is res["plant.Pa"]
    assert find_port(res, "r0") is None


def test_summary_of_known_errors():
    s = summarize(_results())
    assert s["samples"] == 5 and s["t_end_s"] == 4.0
    assert s["position_rmse_mm"] == pytest.approx(math.sqrt((1 + 4 + 9 + 16 + 25) / 5))
    assert s["position_max_mm"] == pytest.approx(5.0)
    assert s["position_final_mm"] == pytest.approx(5.0)
    assert s["orientation_rmse_rad"] == pytest.approx(0.5)
    assert s["bellow_min_mm"] == pytest.approx(200.0)
    assert s["bellow_max_mm"] == pytest.approx(250.0)
    assert s["saturated_steps"] == 2
    assert "base_displacement_max_mm" not in s


def test_transient_figures_split_at_the_window():
    out = transient_figures(_results(), transient_s=2.0)
    assert out["position_e0_mm"] == pytest.approx(1.0)
    assert out["position_ms_share_transient"] == pytest.approx((1 + 4) / 55)
    assert out["position_rmse_after_transient_mm"] == pytest.approx(math.sqrt((9 + 16 + 25) / 3))
    assert out["position_max_after_transient_mm"] == pytest.approx(5.0)
    assert "position_rmse_after_transient_mm" not in transient_figures(_results(), 10.0)


@pytest.mark.parametrize("n", [1, 7, 500, 20001])
def test_row_norms_are_numpys_norms_bit_for_bit(n):
    """The summary's row norms equal np.linalg.norm(axis=1) in every bit, on the strided
    column blocks of a history row (the tables must not move by one ulp)."""
    rows = np.random.default_rng(n).normal(scale=1e-3, size=(n, 158))
    for block in (rows[:, 10:13], rows[:, 13:15], rows[:, 100:103] - rows[0, 100:103]):
        assert row_norms(block).tobytes() == np.linalg.norm(block, axis=1).tobytes()


def test_signal_figures_from_raw_rows_skip_nan_like_nanmin():
    """min/max per row column over several blocks: NaN skipped (as np.nanmin/nanmax),
    an all-NaN column stays NaN, the final value is the last row's."""
    rows = np.random.default_rng(1).normal(size=(1000, 4))
    rows[5::300, 0] = rows[600, 1] = np.nan  # column 0: a NaN in every block
    rows[:, 3] = np.nan
    cols = {f"u.p{j}": ([j], True, None) for j in range(4)}
    acc = RunningSummary(columns=cols, roles={})
    for lo in range(0, 1000, 300):
        block = rows[lo:lo + 300]
        acc.add({"time": np.arange(lo, lo + len(block)) * 1e-3}, rows=block)
    figs = acc.signal_figures()
    with np.errstate(invalid="ignore"), pytest.warns(RuntimeWarning):
        lo_all, hi_all = np.nanmin(rows, axis=0), np.nanmax(rows, axis=0)
    for j in range(3):
        assert figs[f"u.p{j}"]["min"] == lo_all[j] and figs[f"u.p{j}"]["max"] == hi_all[j]
        assert figs[f"u.p{j}"]["final"] == rows[-1, j]
    assert math.isnan(figs["u.p3"]["min"]) and math.isnan(figs["u.p3"]["max"])
