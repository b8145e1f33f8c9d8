"""ZNN activation functions (Eqs. 22-23), elementwise on numpy arrays.

PSAF: ``x^p`` for ``|x| >= 1``, else ``((1 + e^-xi)/(1 - e^-xi)) (1 - e^(-xi x))/(1 + e^(-xi x))``.
The sigmoid branch equals ``tanh(xi x / 2) / tanh(xi / 2)``, which is how it is evaluated
(no overflow for large negative ``xi x``). Both branches equal +-1 at ``|x| = 1``, so the
function is continuous; it is odd for odd ``p``.
"""

from __future__ import annotations

import numpy as np


def laf(x: np.ndarray) -> np.ndarray:
    """Linear activation, Eq. 22."""
    return np.asarray(x, dtype=float)


def psaf(x: np.ndarray, p: int = 3, xi: float = 3.0) -> np.ndarray:
    """Power-sigmoid activation, Eq. 23 (p odd >= 3, xi >= 2)."""
    x = np.asarray(x, dtype=float)
    sig = np.tanh(0.5 * xi * x) / np.tanh(0.5 * xi)
    return np.where(np.abs(x) >= 1.0, x**p, sig)


def activation(name: str, x: np.ndarray, p: int, xi: float) -> np.ndarray:
    return laf(x) if name == "laf" else psaf(x, p, xi)
