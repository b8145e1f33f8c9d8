"""The arm plant shared by the robot models: floating base + 2-section pneumatic continuum
arm, ideal bellow rate control (``CabinRobot`` as is; ``PneumaticCabinRobot`` adds bellow
dynamics and sensor noise on top).

State: bellow lengths ``q`` (m), the previous ``Pa_dot`` and step ``h_prev`` (s) for the
backward-difference ``Pa_ddot`` (0 at the first point, which has no history), and the
saturation flag of the last step. ``q`` integrates the commanded rate
exactly over a step (the rate is held constant) and is clipped to ``[q_min, q_max]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from components.contract import Component, Range, State, inp, out, param
from components.pose import PA_DDOT_UNITS, PA_DOT_UNITS, PA_UNITS
from components.robot.kinematics import (
    ArmGeometry,
    Kinematics,
    backbone,
    forward,
    section_configuration,
)

Q0_PAPER = (0.200, 0.210, 0.190, 0.200, 0.210, 0.190)
BACKBONE_POINTS = 11  # per section, both ends included
_XYZ = ("m", "m", "m")


class ArmPlant(Component):
    """Ports and behaviour of the ideal plant; a model class adds its FMU name."""

    ports = (
        inp("qdot", "m/s", 0.0, "Commanded bellow length rates q11..q23", size=6),
        inp("attitude", "rad", 0.0, "Base attitude (alpha, beta, theta), Eq. 6", size=3),
        out("Pa", PA_UNITS, "End-effector pose [x, y, z, alpha1, alpha2], Eqs. 1, 14-15",
            size=5, depends_on=("attitude",)),
        out("Pa_dot", PA_DOT_UNITS, "Pose rate J(q) qdot, Eq. 17", size=5,
            depends_on=("qdot", "attitude")),
        out("Pa_ddot", PA_DDOT_UNITS,
            "Pose acceleration, backward difference (Pa_dot_k - Pa_dot_k-1)/h", size=5,
            depends_on=("qdot", "attitude")),
        out("q", "m", "Bellow lengths q11..q23", size=6),
        out("r0", _XYZ, "Base CM in the inertial frame, Eq. 13", size=3,
            depends_on=("attitude",)),
        out("backbone", "m",
            f"Arm centreline, {BACKBONE_POINTS} points per section, as x1,y1,z1,x2,...",
            size=2 * BACKBONE_POINTS * 3, depends_on=("attitude",)),
        out("phi", "rad", "Bending-plane angle per section, Eq. 2", size=2),
        out("kappa", "1/m", "Curvature per section, Eq. 2", size=2),
        out("l", "m", "Centreline arc length per section, Eq. 2", size=2),
        out("saturated", "1", "1 if a bellow hit q_min or q_max in the step that ended here"),
        param("d", "m", 0.05, "Bellow distance from the section axis (arm radius)",
              valid=Range(gt=0)),
        param("m0", "kg", 5.0, "Base mass", valid=Range(gt=0)),
        param("m1", "kg", 0.5, "Section 1 mass", valid=Range(gt=0)),
        param("m2", "kg", 0.5, "Section 2 mass", valid=Range(gt=0)),
        param("b0", "m", (0.0, 0.0, 0.1), "Base CM to arm root, base frame", size=3),
        # strictly inside: a bellow that starts on its limit is saturated from the start
        param("q0", "m", Q0_PAPER, "Initial bellow lengths", size=6,
              valid=Range(gt="q_min", lt="q_max")),
        param("q_min", "m", 0.12, "Lower bellow length limit (saturating)", valid=Range(gt=0)),
        param("q_max", "m", 0.28, "Upper bellow length limit (saturating)",
              valid=Range(gt="q_min")),
    )

    def __init__(self) -> None:
        # (key, Kinematics, backbone, (phi, kappa, l)): outputs() runs twice per step and
        # advance() once, all at the same (q, attitude)
        self._memo: tuple | None = None
        self._geo: tuple[tuple, ArmGeometry] | None = None  # (parameter key, geometry)

    @staticmethod
    def geometry(params: Mapping[str, Any]) -> ArmGeometry:
        return ArmGeometry(d=params["d"], m0=params["m0"], m1=params["m1"], m2=params["m2"],
                           b0=tuple(params["b0"]))

    def initial_state(self, params: Mapping[str, Any]) -> State:
        return {"q": np.array(params["q0"], dtype=float), "Pa_dot_prev": np.zeros(5),
                "h_prev": 0.0, "saturated": 0.0}

    def _geometry(self, params: Mapping[str, Any]) -> ArmGeometry:
        """``geometry(params)``, rebuilt only when those parameters change."""
        key = (params["d"], params["m0"], params["m1"], params["m2"],
               np.asarray(params["b0"], dtype=float).tobytes())
        if self._geo is None or self._geo[0] != key:
            self._geo = (key, self.geometry(params))
        return self._geo[1]

    def _memoised(self, q: np.ndarray, attitude: np.ndarray, params: Mapping[str, Any]):
        geo = self._geometry(params)
        # the geometry object is reused while unchanged, so comparing keys is cheap
        key = (q.tobytes(), attitude.tobytes(), geo)
        if self._memo is None or self._memo[0] != key:
            kin = forward(q, attitude, geo, jacobian=True)
            spine = backbone(q, attitude, geo, BACKBONE_POINTS, kin=kin).reshape(-1)
            cfg = (section_configuration(q[0:3], geo.d), section_configuration(q[3:6], geo.d))
            self._memo = (key, kin, spine, tuple(np.array(c) for c in zip(*cfg, strict=True)))
        return self._memo

    def kinematics(self, q: np.ndarray, attitude: np.ndarray,
                   params: Mapping[str, Any]) -> tuple[Kinematics, np.ndarray]:
        """FK with Jacobian and backbone (2 n, 3) m, memoised on (q, attitude, geometry)."""
        memo = self._memoised(q, attitude, params)
        return memo[1], memo[2].reshape(-1, 3)

    def outputs(self, t, state, inputs, params):
        q = state["q"]
        _, kin, spine, (phi, kappa, l) = self._memoised(q, inputs["attitude"], params)
        pa_dot = kin.J @ inputs["qdot"]
        h_prev = state["h_prev"]  # 0 before the first step: no history, no acceleration
        pa_ddot = (pa_dot - state["Pa_dot_prev"]) / h_prev if h_prev > 0 else np.zeros(5)
        return {
            "Pa": kin.Pa, "Pa_dot": pa_dot, "Pa_ddot": pa_ddot, "q": q.copy(), "r0": kin.r0,
            "backbone": spine, "phi": phi, "kappa": kappa, "l": l,
            "saturated": state["saturated"],
        }

    def advance(self, t, h, state, inputs, params):
        kin = self._memoised(state["q"], inputs["attitude"], params)[1]
        q_free = state["q"] + h * inputs["qdot"]
        # = np.clip (NaN included), without its per-call overhead
        q_next = np.minimum(np.maximum(q_free, params["q_min"]), params["q_max"])
        return {"q": q_next, "Pa_dot_prev": kin.J @ inputs["qdot"], "h_prev": float(h),
                "saturated": float((q_next != q_free).any())}
