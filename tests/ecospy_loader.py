"""ecospy for the tests, or a skip: its native library needs libtbb.so.12 (the ``tbb``
package) loaded first, which it does not declare."""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import pytest


def load_ecospy():
    lib = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if not lib.exists():
        pytest.skip("tbb (libtbb.so.12) is not installed: pip install '.[test]'")
    ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
    return pytest.importorskip("ecospy")
