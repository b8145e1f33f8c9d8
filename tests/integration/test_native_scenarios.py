"""Whole bundled runs through the native FMUs equal the in-process Python components.

Each scenario (the paper's loop, and the Broyden and model-based swaps) runs twice over its
full 20 s: as written (the native FMUs, fmus/<Name>.fmu)
and with ``inprocess=True``. Every recorded signal must agree within REL of its physical
quantity's range over the run (``tests.native_equivalence.quantity_scale`` says why not its
own range). ``circle_pneumatic`` (the paper formulation on the 20 ms bellow lag) is left
out: it is chaotic, in-process against itself with gamma changed by 1 ulp its J differs by
2.5 times its range (J grows to 3e6), so no equivalence can be asked of it; its causal
variant is stable.
"""

from __future__ import annotations

import pytest

from orchestrator.run.session import Simulation
from tests.native_equivalence import assert_equivalent, quantity_scale

# the causal update takes the second difference of the sampled q: a 1-ulp difference of q
# (3e-17 m) enters it as 3e-11 m/s^2 at h = 1 ms (see tests/unit/test_native_models.py)
SCENARIOS = {"paper_circle": 1e-9, "paper_clover": 1e-9,
             "paper_circle_causal": 1e-7, "paper_clover_causal": 1e-7,
             "circle_model_based": 1e-9,
             # the secant update divides by |dq|^2 of a micrometre step: in-process against
             # itself with gamma 1 ulp off, Pa_ddot moves by as much as native does (§3.1)
             "circle_broyden": 1e-6,
             "circle_noisy": 1e-9}  # KalmanZnnController: no differences of samples


def record(name: str, inprocess: bool):
    with Simulation.load(name, inprocess=inprocess, keep_results=True) as sim:
        sim.run()
        m = sim.master
        units = {u.name: u for u in m.units}
        kinds = {u.name: type(u).__name__ for u in m.units}
        physical = [units[u].variables[n].physical_unit for u, n in m.plan.signals]
        names = [f"{u}.{n}" for u, n in m.plan.signals]
        return names, m.results[:m.ticks_done].copy(), physical, kinds


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_whole_run_native_equals_in_process(name):
    names, ref, physical, kinds = record(name, inprocess=True)
    native_names, native, _, native_kinds = record(name, inprocess=False)
    assert set(kinds.values()) == {"InProcessUnit"}
    assert set(native_kinds.values()) == {"FmuUnit"}
    assert ref.shape[0] == 20001
    assert_equivalent((names, ref), (native_names, native), rel=SCENARIOS[name],
                      scales=quantity_scale(ref, physical))
