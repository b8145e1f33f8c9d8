"""A process that loaded our pythonfmu FMUs exits cleanly (status 0, no segfault).

pythonfmu 0.7.0 over-releases Python objects (the slave module's globals on every
instantiate, the slave after an error); the adapter compensates with references no
Python object owns. A compensation held in a Python container is dropped at interpreter
exit and the process then crashes while clearing modules, which is what this guards."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import numpy as np
    from orchestrator.cosim.fmu_unit import FmuUnit
    from orchestrator.cosim.scenario import FMU_DIR
    from orchestrator.cosim.units import UnitError
    from components.fmu.build import ensure_built
    ensure_built(["Path", "ZnnController"], FMU_DIR)
    for k in range(3):
        u = FmuUnit("path" + str(k), FMU_DIR / "Path.fmu")
        u.setup(0.0, {{}})
        u.do_step(0.0, 1e-3)
        u.close()
    if {fail!r}:
        bad = FmuUnit("ctrl", FMU_DIR / "ZnnController.fmu")
        try:
            bad.setup(0.0, {{"gamma": -1.0}})
        except UnitError:
            pass
        bad.close()
    # allocation churn after the FMUs (this reliably reused the over-released memory)
    from hypothesis import given, settings, strategies as st

    @settings(max_examples=50, deadline=None, database=None)
    @given(st.floats(0, 1))
    def churn(x):
        pass

    churn()
    print("ok", flush=True)
""")


@pytest.mark.parametrize("fail", [False, True])
def test_process_exits_cleanly_after_fmus(fail):
    proc = subprocess.run([sys.executable, "-c", SCRIPT.format(fail=fail)],
                          capture_output=True, text=True, timeout=120)
    assert proc.stdout.strip() == "ok", proc.stderr[-2000:]
    assert proc.returncode == 0, f"exit status {proc.returncode}: {proc.stderr[-2000:]}"
