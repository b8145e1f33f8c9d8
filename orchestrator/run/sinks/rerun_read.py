"""Reading our Rerun recordings back (tests, ``recover``): the temporal ``Scalars`` per
entity, in tick order."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def rrd_signals(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """entity -> (step, sim_time ns, values (n, k)) of the temporal Scalars, by step."""
    import rerun as rr

    parts: dict[str, list] = {}
    for c in rr.chunk.RrdReader(path).stream().to_chunks():
        if c.is_static:
            continue
        rb = c.to_record_batch()
        if "Scalars:scalars" not in rb.column_names:
            continue
        vals = np.array(rb.column("Scalars:scalars").to_pylist(), dtype=float)
        steps = np.asarray(rb.column("step").to_numpy(), dtype=np.int64)
        ns = rb.column("sim_time").cast("int64").to_numpy()
        parts.setdefault(c.entity_path, []).append((steps, ns, vals))
    out = {}
    for ent, p in parts.items():
        steps = np.concatenate([x[0] for x in p])
        order = np.argsort(steps, kind="stable")
        out[ent] = (steps[order], np.concatenate([x[1] for x in p])[order],
                    np.concatenate([x[2] for x in p])[order])
    return out
