"""NaN and infinity become JSON null everywhere a run writes JSON."""

import json
import math

import numpy as np

from orchestrator.run.recording import json_safe


def test_non_finite_becomes_null_at_any_depth():
    x = {"a": math.nan, "b": [1.5, math.inf, (2, -math.inf)], "c": np.float64("nan"),
         "d": np.int64(3), "e": "text", "f": None, "g": True}
    out = json_safe(x)
    assert out == {"a": None, "b": [1.5, None, [2, None]], "c": None, "d": 3, "e": "text",
                   "f": None, "g": True}
    assert type(out["d"]) is int
    json.dumps(out, allow_nan=False)  # raises if anything non-finite is left
