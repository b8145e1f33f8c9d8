"""What the controllers (ZNN, Broyden, model-based) share: the port set, J(0) and J^+.

Kept outside any one model's folder so the controllers do not import each other.
"""

from __future__ import annotations

import numpy as np

from components.contract import Range, inp, out, param
from components.pose import PA_DDOT_UNITS, PA_DOT_UNITS, PA_UNITS

# J(0) of CabinRobot at its default q0, from the model-free calibration
# (orchestrator.cosim.calibration, central differences of +-0.1 mm, printed to 6 decimals);
# a test checks it is still what the calibration gives.
J0_DEFAULT = (
    0.034325, 3.129953, -3.061303, 0.108971, 1.154682, -0.936739,
    -3.664261, 1.832131, 1.832131, -1.299671, 0.649835, 0.649835,
    0.288989, -0.626233, 1.204211, 0.299529, -0.126108, 0.725167,
    -28.080149, 14.040193, 14.040193, -29.654722, 14.827480, 14.827480,
    0.000000, -11.546994, 11.546994, 0.000000, -11.546994, 11.546994,
)


# row-major 5x6 Jacobian: rows 1-3 (m/m) are dimensionless, rows 4-5 are rad/m
J_UNITS = ("1",) * 18 + ("rad/m",) * 12


def controller_ports(extra: tuple = ()) -> tuple:
    """The port set every controller shares (ZNN, Broyden, model-based), plus ``extra``."""
    return (
        inp("Pd", PA_UNITS, 0.0, "Desired pose [x, y, z, alpha1, alpha2]", size=5),
        inp("Pd_dot", PA_DOT_UNITS, 0.0, "Desired pose rate", size=5),
        inp("Pa", PA_UNITS, 0.0, "Measured pose", size=5),
        inp("Pa_dot", PA_DOT_UNITS, 0.0, "Measured pose rate", size=5),
        inp("Pa_ddot", PA_DDOT_UNITS, 0.0, "Measured pose acceleration", size=5),
        inp("zeta", PA_DOT_UNITS, 0.0, "Additive noise in the control law, Eq. 27", size=5),
        inp("q", "m", 0.0, "Measured bellow lengths (unused by the model-free law)", size=6),
        out("qdot", "m/s", "Commanded bellow length rates", size=6,
            depends_on=("Pd", "Pd_dot", "Pa", "zeta")),
        out("e", PA_UNITS, "Tracking error Pd - Pa, Eq. 18", size=5, depends_on=("Pd", "Pa")),
        out("eps", PA_DOT_UNITS, "Jacobian residual Pa_dot - J qdot, Eq. 24", size=5,
            depends_on=("Pd", "Pd_dot", "Pa", "zeta", "Pa_dot")),
        out("J", J_UNITS, "Jacobian estimate, row-major 5x6 (m/m rows 1-3, rad/m rows 4-5)",
            size=30),
        param("gamma", "1/s", 5.0, "ZNN gain (> 0)", valid=Range(gt=0)),
        param("J0", J_UNITS, J0_DEFAULT, "Initial Jacobian estimate, row-major 5x6", size=30,
              valid=Range(finite=True, nonzero=True,
                          note="give it or calibrate it from the plant")),
        param("sigma_min", "1", 1e-3, "Singular value below which J^+ is damped (> 0)",
              valid=Range(gt=0)),
        param("damping", "1", 1e-3, "Largest damping lambda of J^+ (>= 0)", valid=Range(ge=0)),
        *extra,
    )


def damped_pinv(J: np.ndarray, sigma_min: float, damping: float) -> np.ndarray:
    """Moore-Penrose inverse, damped when the smallest singular value is below sigma_min."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    smin = s[-1]
    lam2 = damping**2 * (1.0 - (smin / sigma_min) ** 2) if smin < sigma_min else 0.0
    return (Vt.T * (s / (s * s + lam2))) @ U.T
