"""The master's end-of-run semantics when a unit terminates the simulation itself
(FMI 2: ``fmi2DoStep`` returns ``fmi2Discard`` and ``fmi2Terminated`` is true), on tiny
in-process units. The FMU path is tested in tests/integration/test_general_fmus.py.

    src -> stop (ft) -> after (ft)       ``stop`` asks to end during the step from t_stop
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.cosim.master import Connection, Master
from orchestrator.cosim.units import InProcessUnit, UnitTerminated
from tests.unit.test_master import Gain, Source

H = 0.001


class Stopping(InProcessUnit):
    """A Gain that ends the simulation in the step from ``t_stop`` (s), having got to
    ``reach`` (a fraction of that step)."""

    def __init__(self, name, t_stop, reach):
        super().__init__(name, Gain)
        self.t_stop, self.reach = t_stop, reach

    def do_step(self, t, h):
        if t >= self.t_stop - 1e-12:
            raise UnitTerminated(self.name, t, t + self.reach * h, "done")
        super().do_step(t, h)


def run(t_stop, reach, stop=0.01):
    units = [InProcessUnit("src", Source), Stopping("stop", t_stop, reach),
             InProcessUnit("after", Gain)]
    for u in units:
        u.setup(0.0, {})
    conns = [Connection("src", "y", "stop", "u"), Connection("stop", "y", "after", "u")]
    m = Master(units, conns, 0.0, stop, H)
    m.run()
    return m


@pytest.mark.parametrize("k_stop", [0, 3, 9])
def test_a_unit_that_gets_to_the_step_end_has_that_tick_recorded_last(k_stop):
    """Stop during the step from t_k: ticks 0..k+1 are recorded, the units after the
    stopping one finished the step (their step count reads k + 1 at the last tick), and
    the master names the unit and the time."""
    m = run(k_stop * H, reach=1.0)
    assert m.terminated is not None and m.terminated.unit == "stop"
    assert m.terminated.last_time == pytest.approx((k_stop + 1) * H)
    assert m.ticks_done == k_stop + 2 and m.n_steps == k_stop + 1
    z_after = m.signal("after", ["z"])[:, 0]
    np.testing.assert_array_equal(z_after, np.arange(k_stop + 2))
    # the stopping unit did not complete its last step: its count stays at k
    assert m.signal("stop", ["z"])[-1, 0] == k_stop
    np.testing.assert_allclose(m.signal("after", ["y"])[:, 0], 4 * (m.times + 1), atol=1e-15)
    with pytest.raises(StopIteration):
        m.step()


def test_a_unit_that_stops_inside_the_step_ends_the_run_at_its_start():
    """Got to half the step: no sample at t_(k+1) (not every unit is there), the run ends
    at t_k, the last tick every unit reached."""
    m = run(4 * H, reach=0.5)
    assert m.terminated.last_time == pytest.approx(4.5 * H)
    assert m.ticks_done == 5 and m.times[-1] == pytest.approx(4 * H)


def test_without_a_request_the_run_goes_to_its_stop_time():
    m = run(1.0, reach=1.0)
    assert m.terminated is None and m.ticks_done == 11
