"""Native FMU vs in-process Python: a generic equivalence check for any component.

``step_alone`` drives one unit (an ``InProcessUnit`` or an ``FmuUnit`` over the native FMU)
with the same parameters and the same inputs per step and records every Real output;
``assert_equivalent`` compares two such records (or two masters' results) column by
column within ``rel`` of each signal's range over the run.

Usage for a model with inputs::

    ref = step_alone(InProcessUnit("u", Cls), params, inputs, steps, h)
    nat = step_alone(FmuUnit("u", native_dir), params, inputs, steps, h)
    assert_equivalent(ref, nat, names)

``inputs(k)`` gives the flat input values (name -> float) to set before step ``k``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.cosim.units import Unit

Inputs = Callable[[int], Mapping[str, float]] | None


def step_alone(unit: Unit, params: Mapping[str, Any], inputs: Inputs, steps: int,
               h: float, t0: float = 0.0) -> tuple[list[str], np.ndarray]:
    """(output names, (steps + 1, n_outputs) array): outputs read at t0 + k h, k = 0..steps,
    after setting ``inputs(k)``; the unit is closed afterwards."""
    try:
        unit.setup(t0, dict(params))
        names = unit.outputs()
        out_vrs = unit.vrs(names)
        rows = []
        for k in range(steps + 1):
            if inputs is not None:
                values = inputs(k)
                if values:
                    in_names = list(values)
                    unit.set_real(unit.vrs(in_names),
                                  np.array([values[n] for n in in_names], dtype=float))
            rows.append(unit.get_real(out_vrs).copy())
            if k < steps:
                unit.do_step(t0 + k * h, h)
        return names, np.array(rows)
    finally:
        unit.close()


def scale(reference: np.ndarray) -> np.ndarray:
    """Per column: the range over the run, else the largest magnitude, else 1e-300 (an
    all-zero reference must be matched exactly)."""
    ptp = np.ptp(reference, axis=0)
    big = np.max(np.abs(reference), axis=0)
    return np.where(ptp > 0, ptp, np.where(big > 0, big, 1e-300))


def quantity_scale(reference: np.ndarray, units: Sequence[str]) -> np.ndarray:
    """Per column: the range of its physical quantity over the run, the largest range among
    the columns with the same unit (``units``, one per column); ``scale`` where that is 0.

    For a closed loop the per-signal range can sit far below the arithmetic's own scale:
    on the paper circle alpha1 stays within 1e-8 rad of 0 while the plant's J (~30 rad/m)
    turns a 1-ulp difference of q (3e-17 m) into 1e-15 rad, and Pa_ddot = dPa_dot/h
    multiplies that by 1/h; no two implementations of the SVD-based law agree closer."""
    ptp = np.ptp(reference, axis=0)
    by_unit: dict[str, float] = {}
    for unit, span in zip(units, ptp, strict=True):
        by_unit[unit] = max(by_unit.get(unit, 0.0), float(span))
    q = np.array([by_unit[u] for u in units])
    return np.where(q > 0, q, scale(reference))


def worst(reference: np.ndarray, other: np.ndarray,
          scales: np.ndarray | None = None) -> tuple[float, int]:
    """The largest |other - reference| / scale over the run (``scales`` per column, else
    ``scale(reference)``), and its column."""
    err = np.abs(other - reference) / (scale(reference) if scales is None else scales)
    err = np.where(np.isnan(other) & np.isnan(reference), 0.0, err)
    per_col = np.max(err, axis=0) if err.size else np.zeros(0)
    col = int(np.argmax(per_col)) if per_col.size else 0
    return (float(per_col[col]) if per_col.size else 0.0), col


def assert_equivalent(reference: tuple[Sequence[str], np.ndarray] | np.ndarray,
                      other: tuple[Sequence[str], np.ndarray] | np.ndarray,
                      names: Sequence[str] | None = None, rel: float = 1e-9,
                      scales: np.ndarray | None = None) -> float:
    """Fail naming the worst signal when ``other`` differs from ``reference`` by more
    than ``rel`` of that signal's range (or of ``scales``, per column) anywhere in the run;
    returns the worst ratio."""
    if isinstance(reference, tuple):
        names, reference = reference[0], reference[1]
    if isinstance(other, tuple):
        assert list(other[0]) == list(names), "the two runs record different outputs"
        other = other[1]
    assert reference.shape == other.shape, (reference.shape, other.shape)
    assert np.all(np.isfinite(reference)), "the reference run has non-finite values"
    err, col = worst(reference, other, scales)
    label = names[col] if names is not None and len(names) > col else f"column {col}"
    assert err <= rel, (f"{label}: native differs from Python by {err:.3g} of its range "
                        f"(allowed {rel:g})")
    return err


def unzipped(fmu: Path, dest: Path) -> Path:
    """The FMU extracted once into ``dest`` (an FmuUnit on a folder does not unzip again)."""
    import zipfile

    if not (dest / "modelDescription.xml").exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(dest)
    return dest
