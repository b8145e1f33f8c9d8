"""The master's semantics on tiny in-process units (no FMI), against hand-derived facts.

Topologies are drawn in each test's docstring; ``->`` is a connection, ``(ft)`` marks an
output with direct feedthrough from the unit's input.
"""

from __future__ import annotations

import numpy as np
import pytest

from components.contract import Component, inp, out
from orchestrator.cosim import units as units_module
from orchestrator.cosim.master import TIMING_BLOCK, Connection, CycleError, Master, timed_ticks
from orchestrator.cosim.units import InProcessUnit, UnitError


class Source(Component):
    """y(t) = t + 1 (no inputs); y is NaN from t >= nan_at (s)."""

    fmu_name = "Source"
    nan_at = np.inf
    ports = (out("y", "1", "t + 1"),)

    def outputs(self, t, state, inputs, params):
        return {"y": np.nan if t >= self.nan_at else t + 1.0}


class Gain(Component):
    """y = 2 u (feedthrough); z = number of steps taken (state, no feedthrough)."""

    fmu_name = "Gain"
    ports = (inp("u", "1", 0.0, "input"), out("y", "1", "2 u", depends_on=("u",)),
             out("z", "1", "steps taken"))

    def initial_state(self, params):
        return {"n": 0}

    def outputs(self, t, state, inputs, params):
        return {"y": 2.0 * inputs["u"], "z": float(state["n"])}

    def advance(self, t, h, state, inputs, params):
        return {"n": state["n"] + 1}


def units(*specs):
    result = [InProcessUnit(name, cls) for name, cls in specs]
    for u in result:
        u.setup(0.0, {})
    return result


def test_feedthrough_is_evaluated_in_order_at_each_tick():
    """src -> g1 (ft) -> g2 (ft): g2.y(t_k) = 4 (t_k + 1) at every tick, no delay."""
    us = units(("g2", Gain), ("g1", Gain), ("src", Source))  # declared out of order on purpose
    m = Master(us, [Connection("src", "y", "g1", "u"), Connection("g1", "y", "g2", "u")],
               0.0, 0.01, 0.001)
    m.run()
    t = m.times
    assert len(t) == 11 and t[-1] == pytest.approx(0.01)
    np.testing.assert_allclose(m.signal("g2", ["y"])[:, 0], 4 * (t + 1), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(m.signal("g2", ["z"])[:, 0], np.arange(11))
    reads = [(u, o) for u, outs in m.plan.order for o in outs]
    assert reads.index(("src", "y")) < reads.index(("g1", "y")) < reads.index(("g2", "y"))


def test_integer_ticks_do_not_accumulate_rounding():
    """t_k = t0 + k h exactly as computed, never by repeated addition."""
    us = units(("src", Source))
    m = Master(us, [], 0.0, 1.0, 0.1)
    m.run()
    np.testing.assert_array_equal(m.times, 0.0 + np.arange(11) * 0.1)


def test_cycle_is_rejected_and_a_delayed_connection_breaks_it():
    """g1 (ft) -> g2 (ft) -> g1: a loop of feedthrough; delayed g2 -> g1 reads g2 at t_(k-1)."""
    conns = [Connection("g1", "y", "g2", "u"), Connection("g2", "y", "g1", "u")]
    with pytest.raises(CycleError):
        Master(units(("g1", Gain), ("g2", Gain)), conns, 0.0, 0.01, 0.001)
    delayed = [conns[0], Connection("g2", "y", "g1", "u", delayed=True)]
    m = Master(units(("g1", Gain), ("g2", Gain)), delayed, 0.0, 0.003, 0.001)
    m.run()  # all zeros: the loop starts from u = 0 and doubles zero
    np.testing.assert_array_equal(m.signal("g1", ["y"])[:, 0], 0.0)


class VecGain(Component):
    """y[i] = u[i] (feedthrough, elementwise), 2 elements."""

    fmu_name = "VecGain"
    ports = (inp("u", "1", 0.0, "input", size=2), out("y", "1", "u", size=2, depends_on=("u",)))

    def outputs(self, t, state, inputs, params):
        return {"y": np.array(inputs["u"], float)}


def cycle_error(specs, conns) -> CycleError:
    with pytest.raises(CycleError) as info:
        Master(units(*specs), conns, 0.0, 0.01, 0.001)
    return info.value


def test_a_cycle_is_reported_as_its_connections_and_nothing_downstream():
    """g1 (ft) <-> g2 (ft), g2 -> g3 (ft): only the two connections of the loop; g3.y, which
    is stuck too, is not named."""
    loop = [Connection("g1", "y", "g2", "u"), Connection("g2", "y", "g1", "u")]
    err = cycle_error((("g1", Gain), ("g2", Gain), ("g3", Gain)),
                      [loop[0], Connection("g2", "y", "g3", "u"), loop[1]])
    assert err.cycles == [loop]
    assert str(err) == ("feedthrough cycle with no delayed connection: g1.y -> g2.u, "
                        "g2.y -> g1.u (declare one of them delayed = true)")
    assert "g3.y" in err.stuck and "g3" not in str(err)


def test_loop_order_follows_the_loop_not_the_declaration():
    """a -> b -> c -> a, declared b->c, a->b, c->a: reported from the first declared
    connection along the loop."""
    ab, bc, ca = (Connection(s, "y", t, "u") for s, t in ("ab", "bc", "ca"))
    err = cycle_error((("a", Gain), ("b", Gain), ("c", Gain)), [bc, ab, ca])
    assert err.cycles == [[bc, ca, ab]]


def test_separate_cycles_are_each_reported():
    """a <-> b and c <-> d, independent; a third loop e <-> f broken by a delayed connection
    is not a cycle."""
    ab, ba, cd, dc = (Connection(s, "y", t, "u") for s, t in ("ab", "ba", "cd", "dc"))
    broken = [Connection("e", "y", "f", "u"), Connection("f", "y", "e", "u", delayed=True)]
    err = cycle_error([(n, Gain) for n in "abcdef"], [cd, ab, dc, ba, *broken])
    assert err.cycles == [[cd, dc], [ab, ba]]
    assert str(err).count("feedthrough cycle") == 2 and "e.y" not in str(err)


def test_a_self_loop_is_a_cycle_of_one_connection():
    """g.y -> g.u with y fed through from u."""
    c = Connection("g", "y", "g", "u")
    err = cycle_error((("g", Gain),), [c])
    assert err.cycles == [[c]] and "g.y -> g.u (declare" in str(err)


def test_output_without_feedthrough_closes_no_loop():
    """g1.z (state only) -> g2 (ft) -> g1: no cycle, g2.y read after g1.z."""
    m = Master(units(("g1", Gain), ("g2", Gain)),
               [Connection("g1", "z", "g2", "u"), Connection("g2", "y", "g1", "u")],
               0.0, 0.002, 0.001)
    m.run()
    np.testing.assert_array_equal(m.signal("g2", ["y"])[:, 0], 2.0 * np.arange(3))


def test_vector_links_are_merged_only_for_whole_ports_element_by_element():
    """a.y[i] -> b.u[i] (whole ports) is one link; b.y[1] -> a.u[2], b.y[2] -> a.u[1]
    (crossed) are two."""
    straight = [Connection("a", f"y[{i}]", "b", f"u[{i}]") for i in (1, 2)]
    crossed = [Connection("b", "y[1]", "a", "u[2]"), Connection("b", "y[2]", "a", "u[1]")]
    err = cycle_error((("a", VecGain), ("b", VecGain)), straight + crossed)
    assert len(err.cycles) == 1 and sorted(err.cycles[0], key=str) == sorted(
        straight + crossed, key=str)
    assert err.links[0][0] == "a.y -> b.u"
    assert sorted(err.links[0][1:]) == ["b.y[1] -> a.u[2]", "b.y[2] -> a.u[1]"]


def test_non_finite_output_names_the_unit_that_produced_it(monkeypatch):
    """src (NaN from t = 2 ms) -> g (ft): the error blames src, not g, and keeps ticks 0, 1."""
    monkeypatch.setattr(Source, "nan_at", 0.002)
    m = Master(units(("src", Source), ("g", Gain)), [Connection("src", "y", "g", "u")],
               0.0, 0.01, 0.001)
    with pytest.raises(UnitError) as info:
        m.run()
    err = info.value
    assert (err.unit, err.status, err.time) == ("src", "non-finite output", 0.002)
    assert "non-finite values in y" in str(err)
    assert m.ticks_done == 2
    assert np.isfinite(m.results[:2]).all()


def test_non_finite_is_blamed_on_its_producer_when_outputs_are_screened_together(monkeypatch):
    """a (NaN from 2 ms), b -> g (ft), a unconnected: the gets of a and b share one screen
    (before g's set); the error still blames a (the first producer), a's NaN is kept out of
    the recorded row, and g never receives a non-finite input."""
    monkeypatch.setattr(Source, "nan_at", 0.002)
    seen = []
    real_set = InProcessUnit.set_real

    def spy(self, vrs, values):
        seen.append(np.array(values, float))
        real_set(self, vrs, values)
    monkeypatch.setattr(InProcessUnit, "set_real", spy)
    m = Master(units(("a", Source), ("b", Source), ("g", Gain)),
               [Connection("b", "y", "g", "u")], 0.0, 0.01, 0.001)
    with pytest.raises(UnitError) as info:
        m.run()
    assert (info.value.unit, info.value.time) == ("a", 0.002)
    assert np.isfinite(np.concatenate(seen)).all() and len(seen) == 2
    assert m.ticks_done == 2
    assert np.isnan(m.results[2]).all()  # nothing of the failed tick read before a


class _Collect:
    """A sink that copies every block it is handed."""

    def __init__(self):
        self.blocks = []

    def write(self, first, block):
        self.blocks.append((first, block.copy()))

    def rows(self):
        assert [f for f, _ in self.blocks] == list(np.cumsum([0] + [len(b) for _, b in
                                                                    self.blocks[:-1]]))
        return np.concatenate([b for _, b in self.blocks])


@pytest.mark.parametrize("flush_every", [1, 3, 7])
def test_a_window_master_hands_the_sinks_the_same_ticks_as_a_keeping_one(flush_every,
                                                                         monkeypatch):
    """g1.y -> g2.u delayed, src -> g1 (ft): the window (flush_every + 1 rows) still feeds
    the delayed input its previous tick; the sinks see every tick once, in order."""
    monkeypatch.setattr(Master, "flush_every", flush_every)
    runs = []
    for keep in (True, False):
        us = units(("src", Source), ("g1", Gain), ("g2", Gain))
        m = Master(us, [Connection("src", "y", "g1", "u"),
                        Connection("g1", "y", "g2", "u", delayed=True)], 0.0, 0.02, 0.001,
                   keep=keep)
        sink = _Collect()
        m.observe(sink)
        m.run()
        m.flush()
        runs.append(sink.rows())
        if keep:
            np.testing.assert_array_equal(runs[0], m.results)
        else:
            assert len(m._buf) == flush_every + 1
            with pytest.raises(RuntimeError, match="keep=True"):
                m.results  # noqa: B018
            np.testing.assert_array_equal(m.last_row, runs[0][-1])
    assert runs[0].shape == (21, 5)  # src.y, g1.y, g1.z, g2.y, g2.z
    np.testing.assert_array_equal(runs[1], runs[0])
    # the delayed input: g2.y(t_k) = 2 g1.y(t_{k-1}) = 4 t_{k-1} + 4
    g2y = runs[0][:, [s == ("g2", "y") for s in m.plan.signals].index(True)]
    np.testing.assert_allclose(g2y[1:], 4 * (np.arange(20) * 1e-3 + 1), rtol=0, atol=1e-12)


class Busy(Component):
    """Each doStep costs, on a fake clock, ``heavy`` ns at every ``period``-th step and 1 ns
    at the others."""

    fmu_name = "Busy"
    clock = [0]
    period, heavy = 8, 1000
    ports = (out("z", "1", "steps taken"),)

    def initial_state(self, params):
        return {"n": 0}

    def outputs(self, t, state, inputs, params):
        return {"z": float(state["n"])}

    def advance(self, t, h, state, inputs, params):
        self.clock[0] += self.heavy if state["n"] % self.period == 0 else 1
        return {"n": state["n"] + 1}


def busy_master(monkeypatch, steps: int, period: int) -> Master:
    monkeypatch.setattr(units_module, "_perf_ns", lambda: Busy.clock[0])
    monkeypatch.setattr(Busy, "period", period)
    return Master(units(("b", Busy)), [], 0.0, steps * 1e-3, 1e-3)


def do_step_ns(m: Master) -> int:
    return m.units[0].wall_ns["fmi2DoStep"]


@pytest.mark.parametrize("start, end", [(0, 8000), (3, 50), (0, 7), (5, 5), (0, 1)])
def test_timed_ticks_stand_for_every_tick_once(start, end):
    samples = list(timed_ticks(start, end))
    assert sum(w for _, w in samples) == end - start
    assert len(samples) == -(-(end - start) // TIMING_BLOCK)
    for j, (tick, w) in enumerate(samples):
        lo = start + j * TIMING_BLOCK
        assert lo <= tick < lo + w <= end


def test_sampled_timing_is_exact_for_a_steady_load_run_in_pieces(monkeypatch):
    """Every step costs 1000 ns: the estimate is exact, also over several run() calls, one
    starting on an evaluated tick, and the units time every call again afterwards."""
    m = busy_master(monkeypatch, 1003, period=1)
    m.run(until_tick=10)
    m.run(until_tick=517)
    m.step()
    m.run()
    assert do_step_ns(m) == 1003 * 1000
    assert m.units[0].timing_weight == 1


def test_sampled_timing_does_not_alias_with_a_periodic_load(monkeypatch):
    """One heavy step in 8, in phase with the blocks: a fixed place in each block would see
    always the heavy step or never; the estimate is within 3% of the truth, which
    Master.step (every call timed) gives exactly."""
    truth = 1000 * 1000 + 7000 * 1
    m = busy_master(monkeypatch, 8000, period=8)
    m.run()
    assert do_step_ns(m) == pytest.approx(truth, rel=0.03)
    m = busy_master(monkeypatch, 8000, period=8)
    for _ in range(8000):
        m.step()
    assert do_step_ns(m) == truth


def test_a_failed_run_leaves_every_call_timed(monkeypatch):
    monkeypatch.setattr(Source, "nan_at", 0.002)
    m = Master(units(("src", Source), ("g", Gain)), [Connection("src", "y", "g", "u")],
               0.0, 0.01, 0.001)
    with pytest.raises(UnitError):
        m.run()
    assert [u.timing_weight for u in m.units] == [1, 1]
