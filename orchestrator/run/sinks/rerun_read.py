"""Reading our Rerun recordings back (tests, ``recover``): the temporal ``Scalars`` per
port, in tick order (a port logged in parts of one unit each, ``<port>/<first>-<last>``,
is put back together)."""

from __future__ import annotations

import re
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
    return _joined(out)


_PART = re.compile(r"^(.*)/(\d+)-(\d+)$")


def _joined(signals: dict) -> dict:
    """The parts ``<port>/<first>-<last>`` of a port joined column-wise, in index order."""
    pieces: dict[str, list] = {}
    out = {}
    for ent, value in signals.items():
        m = _PART.match(ent)
        if m is None:
            out[ent] = value
        else:
            pieces.setdefault(m[1], []).append((int(m[2]), value))
    for port, items in pieces.items():
        items.sort(key=lambda item: item[0])
        steps, ns, _ = items[0][1]
        for _, (s, n, _) in items[1:]:
            assert np.array_equal(s, steps) and np.array_equal(n, ns), port
        out[port] = (steps, ns, np.hstack([v for _, (_, _, v) in items]))
    return out
