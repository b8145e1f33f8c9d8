"""The Rerun sink's hand-built Arrow columns equal what the SDK's own builders give."""

from __future__ import annotations

import numpy as np
import rerun as rr

from orchestrator.run.sinks.rerun_sink import _ScalarColumn, _StripColumn


def test_strip_column_equals_the_sdks():
    strips = np.random.default_rng(0).normal(size=(7, 22, 3))
    want = list(rr.LineStrips3D.columns(strips=list(strips)).partition([1] * 7))[0]
    got = _StripColumn(strips)
    assert got.component_descriptor() == want.component_descriptor()
    assert got.as_arrow_array().equals(want.as_arrow_array())


def test_scalar_column_equals_the_sdks():
    values = np.random.default_rng(1).normal(size=(9, 5))
    want = list(rr.Scalars.columns(scalars=values))[0]
    got = _ScalarColumn(values)
    assert got.component_descriptor() == want.component_descriptor()
    assert got.as_arrow_array().equals(want.as_arrow_array())
