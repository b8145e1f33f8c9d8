"""Path: the paper's desired trajectories with analytic derivatives (Sec. "Simulation results").

With ``Td`` the duration, ``k`` the size and ``c`` the start point:

- circle (tilted by ``tilt`` about x), ``s = sin^2(0.5 pi t / Td)``, ``u = 2 pi s``:
  ``X = k cos u - k + cx``, ``Y = k cos(tilt) sin u + cy``, ``Z = k sin(tilt) sin u + cz``
- clover: ``X = k sin(3 pi t/Td) cos(pi t/Td) + cx``,
  ``Y = k sin(3 pi t/Td) sin(pi t/Td) + cy``, ``Z = cz``

The orientation is held at ``orientation = (alpha1, alpha2)`` (rad). Lengths m, time s.
"""

from __future__ import annotations

import math

import numpy as np

from components.contract import Component, Range, Type, out, param
from components.pose import PA_DOT_UNITS, PA_UNITS


class DesiredPath(Component):
    fmu_name = "Path"
    fmu_description = "Desired end-effector pose: the paper's circle or clover, analytic rate"
    ports = (
        out("Pd", PA_UNITS, "Desired pose [x, y, z, alpha1, alpha2]", size=5),
        out("Pd_dot", PA_DOT_UNITS, "Desired pose rate (analytic)", size=5),
        param("shape", "1", "circle", "circle or clover", type=Type.STRING,
              choices=("circle", "clover")),
        param("size", "m", 0.05, "Circle radius k1 / clover amplitude k2 (paper: 0.05 / 0.02)",
              valid=Range(ge=0)),
        param("start", "m", (0.0875, 0.0, 0.4362), "Offset (cx, cy, cz): the circle's start "
              "point, the clover's centre", size=3),
        param("duration", "s", 20.0, "Task duration Td", valid=Range(gt=0)),
        param("tilt", "rad", float(np.pi / 6), "Circle plane tilt about x"),
        param("orientation", "rad", (0.0, 1.11), "Desired (alpha1, alpha2)", size=2),
    )

    def outputs(self, t, state, inputs, params):
        (x, y, z), vel = _path_floats(params["shape"], t, params["size"], params["duration"],
                                      params["tilt"])
        (cx, cy, cz), (a1, a2) = params["start"].tolist(), params["orientation"].tolist()
        return {"Pd": np.array((x + cx, y + cy, z + cz, a1, a2)),
                "Pd_dot": np.array((*vel, 0.0, 0.0))}


def path_point(shape: str, t: float, k: float, td: float, tilt: float):
    """Position relative to the offset (m) and its time derivative (m/s) at time t (s)."""
    pos, vel = _path_floats(shape, t, k, td, tilt)
    return np.array(pos), np.array(vel)


def _path_floats(shape: str, t: float, k: float, td: float, tilt: float):
    """``path_point`` as two 3-tuples of Python floats: it runs every step, where numpy
    calls on scalars cost more than the arithmetic."""
    t, k, td, tilt = float(t), float(k), float(td), float(tilt)
    if shape == "circle":
        a = 0.5 * math.pi * t / td
        sa = math.sin(a)
        s = sa ** 2
        ds = 2 * sa * math.cos(a) * 0.5 * math.pi / td
        u, du = 2 * math.pi * s, 2 * math.pi * ds
        cu, su = math.cos(u), math.sin(u)
        ct, st = math.cos(tilt), math.sin(tilt)
        return ((k * cu - k, k * ct * su, k * st * su),
                (-k * su * du, k * ct * cu * du, k * st * cu * du))
    w3, w1 = 3 * math.pi / td, math.pi / td
    s3, c3, s1, c1 = math.sin(w3 * t), math.cos(w3 * t), math.sin(w1 * t), math.cos(w1 * t)
    return ((k * s3 * c1, k * s3 * s1, 0.0),
            (k * (w3 * c3 * c1 - w1 * s3 * s1), k * (w3 * c3 * s1 + w1 * s3 * c1), 0.0))
