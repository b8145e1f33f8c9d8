"""Python API: load a scenario, run it (whole or step by step), read results, summarise.

    from orchestrator.run.session import Simulation
    with Simulation.load("paper_circle", overrides={"controller.gamma": 3.0}) as sim:
        sim.run_until(5.0)
        print(sim.get("plant.Pa"))
        sim.run()
        res = sim.results()          # {"time": (n,), "plant.Pa": (n, 5), ...}
        print(sim.summary())
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from components import REGISTRY
from orchestrator.cosim.calibration import calibrate_jacobian
from orchestrator.cosim.master import Master
from orchestrator.cosim.ports import parse_port_ref
from orchestrator.cosim.scenario import ComponentSpec, Scenario, load_scenario
from orchestrator.cosim.units import InProcessUnit, Unit, UnitError
from orchestrator.run.metrics import summarize


def make_unit(spec: ComponentSpec, log_sink=None) -> Unit:
    """The unit of a checked component: an FmuUnit, or our component in-process.
    ``log_sink(unit, status, category, message)`` receives the FMU's log messages."""
    if spec.fmu is None:
        return InProcessUnit(spec.name, REGISTRY[spec.component])
    from orchestrator.cosim.fmu_unit import FmuUnit

    return FmuUnit(spec.name, spec.fmu, log_sink=log_sink)


def _open(method):
    """Refuse a closed simulation: its units are freed, and an FMU called after
    fmi2FreeInstance crashes the process."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        if self._closed:
            raise RuntimeError(f"the simulation is closed: {method.__name__}() needs an open "
                               "one (call it inside the with block, or load it again)")
        return method(self, *args, **kwargs)

    return wrapper


class Simulation:
    """A checked scenario with its units set up and a master ready at the start time.

    After :meth:`close` (the end of its ``with`` block) every method raises RuntimeError.
    """

    def __init__(self, scenario: Scenario, log_sink=None):
        self._closed = False
        self.scenario = scenario
        self._log_sink = log_sink
        self.units: list[Unit] = []
        self.calibrated_J0: np.ndarray | None = None
        try:
            self._setup()
            self.master = Master(self.units, scenario.connections, scenario.start,
                                 scenario.stop, scenario.step)
        except BaseException:
            self.close()
            raise

    @classmethod
    def load(cls, source: str | Path | None = None, overrides: dict[str, Any] | None = None,
             stop_time: float | None = None, inprocess: bool = False,
             step: float | None = None) -> Simulation:
        """``stop_time`` and ``step`` (s) replace the scenario file's values."""
        return cls(load_scenario(source, overrides, stop_time, inprocess, step=step))

    def _setup(self) -> None:
        sc = self.scenario
        cal = sc.calibration
        specs = list(sc.components.values())
        if cal:  # the plant first: the controller's J0 comes from driving it
            specs.sort(key=lambda s: s.name != cal["plant"])
        params = {s.name: dict(s.parameters) for s in specs}
        for spec in specs:
            unit = make_unit(spec, self._log_sink)
            self.units.append(unit)
            if cal and spec.name == cal["controller"]:
                for i, v in enumerate(self.calibrated_J0.reshape(-1), start=1):
                    params[spec.name][f"J0[{i}]"] = float(v)
            unit.setup(sc.start, params[spec.name])
            if cal and spec.name == cal["plant"]:
                self.calibrated_J0 = calibrate_jacobian(unit, sc.start, sc.step, cal["delta"])
        order = {name: i for i, name in enumerate(sc.components)}
        self.units.sort(key=lambda u: order[u.name])
        self.parameters = params

    # --- stepping -------------------------------------------------------------------------
    @property
    @_open
    def time(self) -> float:
        """Current communication point (s)."""
        return self.master.time()

    @_open
    def step(self) -> None:
        self.master.step()

    @_open
    def run_until(self, t: float) -> None:
        """Advance to the communication point nearest t (s) and evaluate its outputs."""
        tick = int(round((t - self.master.start) / self.master.step_size))
        self.master.run(until_tick=tick)

    @_open
    def run(self, on_tick=None) -> None:
        self.master.run(on_tick=on_tick)

    # --- variables --------------------------------------------------------------------------
    def _unit(self, comp: str) -> Unit:
        for u in self.units:
            if u.name == comp:
                return u
        raise KeyError(f"unknown component {comp!r}")

    @_open
    def get(self, ref: str) -> Any:
        """Current value of ``component.port`` or ``component.port[i]``, any type (a vector
        port returns an array), read from the unit now: after ``run_until`` these are the
        outputs of the tick just evaluated; after ``step`` the unit is at the next tick and
        has not yet received that tick's inputs."""
        unit, names, scalar = self._resolve(ref)
        if unit.variables[names[0]].type == "Real":
            values = unit.get_real(unit.vrs(names)).copy()
        else:
            values = list(unit.get_values(names).values())
        return values[0] if scalar else np.asarray(values)

    @_open
    def set(self, ref: str, value) -> None:
        """Set an input or a tunable variable. Unconnected inputs keep the value; connected
        ones are overwritten by the master at the next evaluation."""
        unit, names, _ = self._resolve(ref)
        if unit.variables[names[0]].type == "Real":
            unit.set_real(unit.vrs(names), np.broadcast_to(np.asarray(value, float), len(names)))
        else:
            values = value if isinstance(value, list | tuple) else [value] * len(names)
            unit.set_values(dict(zip(names, values, strict=True)))

    def _resolve(self, ref: str):
        parsed = parse_port_ref(ref)
        if parsed is None:
            raise KeyError(f"{ref!r} is not of the form component.port")
        unit = self._unit(parsed.component)
        names = unit.port_names(parsed.name)
        if not names:
            raise KeyError(f"{parsed.component} has no port {parsed.name!r}")
        return unit, names, parsed.name in unit.variables

    # --- results ----------------------------------------------------------------------------
    @_open
    def results(self) -> dict[str, np.ndarray]:
        """Recorded signals keyed by ``component.port``; vectors are (ticks, size) arrays."""
        m = self.master
        out: dict[str, np.ndarray] = {"time": m.times}
        cols: dict[str, list[int]] = {}
        for col, (unit, name) in enumerate(m.plan.signals):
            var = self._unit(unit).variables[name]
            cols.setdefault(f"{unit}.{var.port or name}", []).append(col)
        data = m.results[: m.ticks_done]
        for key, idx in cols.items():
            block = data[:, idx]
            out[key] = block[:, 0] if len(idx) == 1 and "[" not in m.plan.signals[idx[0]][1] \
                else block.copy()
        return out

    @_open
    def summary(self) -> dict[str, Any]:
        return summarize(self.results())

    def close(self) -> None:
        self._closed = True
        for u in self.units:
            try:
                u.close()
            except Exception:  # closing must not hide the original failure
                pass

    @_open
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


__all__ = ["Simulation", "UnitError", "summarize", "make_unit"]
