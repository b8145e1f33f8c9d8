"""Counter-based gaussian noise: a pure function of (seed, step, index), no RNG state.

The same generator is implemented in C in ``components/fmu/native/noise.h``; both give the
same bits and the same doubles (on the same libm), so a native FMU draws the stream its
Python component draws.

- ``bits(seed, step, index) -> int``: 64 random bits,
  ``splitmix64(splitmix64(splitmix64(seed) ^ step) ^ index)``
- ``uniform(seed, step, index) -> float``: in (0, 1), ``((bits >> 12) * 2 + 1) * 2**-53``
- ``gauss(seed, step, index) -> float``: standard normal, Box-Muller (cosine branch) from
  the uniforms at ``2 index`` and ``2 index + 1``
- ``gauss_vector(seed, step, n) -> ndarray``: ``gauss`` at indices ``0 .. n-1``

``step`` is the communication step, ``index`` the element (a component with several noise
sources offsets the index per source). Integers are taken modulo 2**64 (a negative seed is
its two's complement, as a C cast to uint64_t gives).
"""

from __future__ import annotations

import math

import numpy as np

_MASK = (1 << 64) - 1
TWO_PI = 6.283185307179586  # the double nearest 2 pi (== 2.0 * math.pi)


def _mix(x: int) -> int:
    z = (x + 0x9E3779B97F4A7C15) & _MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return z ^ (z >> 31)


def bits(seed: int, step: int, index: int) -> int:
    """64 random bits for (seed, step, index)."""
    return _mix(_mix(_mix(seed & _MASK) ^ (step & _MASK)) ^ (index & _MASK))


def uniform(seed: int, step: int, index: int) -> float:
    """Uniform in the open interval (0, 1)."""
    return float((bits(seed, step, index) >> 12) * 2 + 1) * 2.0 ** -53


def gauss(seed: int, step: int, index: int) -> float:
    """Standard normal sample for (seed, step, index)."""
    u1 = uniform(seed, step, 2 * index)
    u2 = uniform(seed, step, 2 * index + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


def gauss_vector(seed: int, step: int, n: int, offset: int = 0) -> np.ndarray:
    """``gauss`` at indices ``offset .. offset + n - 1`` as a float64 array."""
    return np.array([gauss(seed, step, offset + i) for i in range(n)])
