"""FMU failures reach the master as UnitError with the FMU's own message.

- invalid parameters fail exitInitializationMode; the log names the parameter and its
  allowed range (the messages of ``component.check``);
- an exception in a step is logged with its traceback and returns an error status;
- after the first error only fmi2FreeInstance is called (a second call would crash the
  host with pythonfmu), so the process survives;
- no FMU writes to stdout.
"""

from __future__ import annotations

import numpy as np
import pytest

from components.fmu.build import build_fmu
from orchestrator.cosim.fmu_unit import FmuUnit
from orchestrator.cosim.units import InProcessUnit, UnitError
from tests.integration.raising_component import Exploding

# pythonfmu 0.7.0 reports every Python exception as fmi2Fatal (its C layer has no other
# mapping); a step that logs and returns False is fmi2Discard. Both are error statuses.
ERROR_STATUSES = {"fmi2Error", "fmi2Fatal"}

CASES = [
    ("ZnnController", {"gamma": 0.0}, ["gamma", "gamma > 0"]),
    ("ZnnController", {"gamma": -2.0}, ["gamma = -2.0", "gamma > 0"]),
    ("ZnnController", {"p": 4}, ["p = 4", "odd integer p >= 3"]),
    ("ZnnController", {"p": 1}, ["p = 1", "odd integer p >= 3"]),
    ("ZnnController", {"xi": 1.5}, ["xi = 1.5", "xi >= 2"]),
    ("CabinRobot", {"q_min": 0.25, "q_max": 0.25}, ["q_max = 0.25", "q_max > q_min"]),
    ("CabinRobot", {"q_min": 0.3, "q_max": 0.2}, ["q_max = 0.2", "q_max > q_min (0.3)"]),
    ("ZnnController", {"activation": "relu"}, ["activation", "laf", "psaf"]),
]


@pytest.mark.parametrize(("model", "params", "expected"), CASES)
def test_invalid_parameter_fails_exit_initialization(fmu_dir, capfd, model, params, expected):
    from components import REGISTRY

    unit = FmuUnit("u", fmu_dir / f"{model}.fmu")
    with pytest.raises(UnitError) as info:
        unit.setup(0.0, params)
    err = info.value
    assert err.unit == "u" and err.function == "fmi2ExitInitializationMode"
    assert err.status in ERROR_STATUSES
    for text in expected:
        assert text in err.log_message, err.log_message
    # the same message as the in-process unit gives
    ref = InProcessUnit("u", REGISTRY[model])
    with pytest.raises(UnitError) as ref_info:
        ref.setup(0.0, params)
    # (a native FMU logs one message per problem, the in-process unit joins them with "; ")
    for message in ref_info.value.log_message.split("; "):
        assert message in err.log_message
    # after the error nothing but fmi2FreeInstance reaches the FMU
    assert unit.failed
    with pytest.raises(UnitError, match="only fmi2FreeInstance"):
        unit.get_real(unit.vrs(unit.outputs()[:1]))
    unit.close()
    unit.close()
    assert capfd.readouterr().out == ""


@pytest.fixture(scope="module")
def exploding_fmu(fmu_dir):
    return build_fmu(Exploding, fmu_dir)


def test_exception_in_step_is_logged_with_traceback(exploding_fmu, capfd):
    unit = FmuUnit("boom", exploding_fmu)
    unit.setup(0.0, {"fail_at": 0.005})
    u, y = unit.vrs(["u"]), unit.vrs(["y"])
    h = 1e-3
    with pytest.raises(UnitError) as info:
        for k in range(10):
            unit.set_real(u, np.array([1.0]))
            assert unit.get_real(y)[0] == pytest.approx(2 + k * h)
            unit.do_step(k * h, h)
    err = info.value
    assert err.function == "fmi2DoStep" and err.status in {"fmi2Discard", *ERROR_STATUSES}
    assert err.time == pytest.approx(0.005)
    for text in ("Traceback (most recent call last)", "RuntimeError",
                 "advance exploded at t = 0.005", "raising_component.py"):
        assert text in err.log_message, err.log_message
    assert any(status >= 3 for status, _, _ in unit.log_messages)
    with pytest.raises(UnitError, match="failed in fmi2DoStep"):
        unit.do_step(0.006, h)
    unit.close()
    assert capfd.readouterr().out == ""


def test_exception_in_outputs_fails_get_real(exploding_fmu, capfd):
    unit = FmuUnit("boom", exploding_fmu)
    unit.setup(0.0, {"fail_at": 0.002, "where": "outputs"})
    y = unit.vrs(["y"])
    with pytest.raises(UnitError) as info:
        for k in range(5):
            unit.get_real(y)
            unit.do_step(k * 1e-3, 1e-3)
    err = info.value
    assert err.function == "fmi2GetReal" and err.status in ERROR_STATUSES
    assert "ZeroDivisionError" in err.log_message and "outputs exploded" in err.log_message
    unit.close()  # only fmi2FreeInstance: a second call on this instance would crash
    assert capfd.readouterr().out == ""


def test_exploding_component_matches_in_process_before_failing(exploding_fmu):
    fmu, ref = FmuUnit("a", exploding_fmu), InProcessUnit("a", Exploding)
    try:
        for unit in (fmu, ref):
            unit.setup(0.0, {"fail_at": 1.0})
        vrs = fmu.vrs(["y", "x"])
        for k in range(20):
            for unit in (fmu, ref):
                unit.set_real(fmu.vrs(["u"]), np.array([np.sin(k)]))
            np.testing.assert_array_equal(fmu.get_real(vrs), ref.get_real(vrs))
            for unit in (fmu, ref):
                unit.do_step(k * 1e-3, 1e-3)
    finally:
        fmu.close()
