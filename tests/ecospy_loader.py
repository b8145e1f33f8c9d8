"""ecospy for the tests, or a skip (it needs libtbb.so.12 from the ``tbb`` package loaded
first; ``orchestrator.studies.compare.foreign.load_ecospy`` does that)."""

from __future__ import annotations

import pytest

from orchestrator.studies.compare.foreign import load_ecospy as _load


def load_ecospy():
    module = _load()
    if module is None:
        pytest.skip("ecospy or tbb (libtbb.so.12) is not installed: pip install '.[test]'")
    return module
