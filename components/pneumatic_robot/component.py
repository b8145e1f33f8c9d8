"""PneumaticCabinRobot: CabinRobot with non-ideal pneumatic bellows and a noisy pose sensor.

Same ports as CabinRobot (the shared :class:`~components.robot.plant.ArmPlant`'s tuple), plus
parameters. Per bellow j, with the command held over a step ``[t_k, t_k + h]``:

- rate limit (valve flow saturation): ``u = clip(qdot_cmd, -rate_max, rate_max)`` (m/s);
- first-order bellow response, ``tau dv/dt = u - v``, discretised exactly:
  ``a = exp(-h/tau)``, ``v_{k+1} = u + (v_k - u) a``,
  ``q_{k+1} = q_k + u h + (v_k - u) tau (1 - a)``; ``tau = 0`` is the ideal plant
  (``v = u``, ``q_{k+1} = q_k + h u``, exactly CabinRobot's arithmetic);
- length limits: ``q_{k+1}`` is clipped to ``[q_min, q_max]``; a clipped bellow has hit its
  stop, so its actual rate is set to 0 (for ``tau > 0``);
- sensor noise: ``Pa = FK(q) + sigma_Pa * n_k``, with ``n_k ~ N(0, I5)`` drawn from the
  counter-based generator ``components.noise`` keyed by ``(seed, step index k, element)``,
  so runs and restored states repeat exactly, and the C twin draws the same numbers.
  Only ``Pa`` is noisy; ``Pa_dot``, ``Pa_ddot``, ``q``, ``r0``, the backbone and the section
  configuration are true values, and ``Pa_true`` is ``FK(q)`` without the noise (what a
  noisy run's tracking error is measured against).

Outputs use the *actual* bellow rate at ``t_k`` (the right limit ``v(t_k+)``):
``Pa_dot = J(q_k) v(t_k+)``, with ``v(t_k+) = u_k`` for ``tau = 0`` (the rate jumps with
the command, as in CabinRobot) and ``v(t_k+) = v_k`` (the state; v is continuous) for
``tau > 0``. ``Pa_dot`` and ``Pa_ddot`` therefore keep CabinRobot's declared feedthrough
from ``qdot``: it is real for ``tau = 0`` and structurally zero for ``tau > 0``. The
declaration is per class, not per parameter value, and declaring a dependency that is
numerically absent only constrains the evaluation order, it never gives wrong values.

State: ``q`` (m), the actual rates ``v`` (m/s), CabinRobot's ``Pa_dot_prev``/``h_prev``
for the backward-difference ``Pa_ddot``, ``saturated``, the step index ``step`` and the
noise sample ``noise`` of this step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from components import noise
from components.contract import Range, State, Type, out, param
from components.pose import PA_UNITS
from components.robot.plant import ArmPlant

RATE_MAX_DEFAULT = 1.0  # m/s: far above anything the paper's paths need (a few mm/s)


class PneumaticCabinRobot(ArmPlant):
    fmu_name = "PneumaticCabinRobot"
    fmu_description = ("Space in-cabin robot (CabinRobot kinematics) with first-order, "
                       "rate-limited pneumatic bellows and optional seeded Gaussian noise on Pa")
    ports = ArmPlant.ports + (
        out("Pa_true", PA_UNITS, "End-effector pose FK(q) without the sensor noise (the "
            "truth a noisy run is scored against)", size=5, depends_on=("attitude",)),
        param("tau", "s", 0.0, "Bellow time constant, commanded to actual rate (0: ideal)",
              valid=Range(ge=0, finite=True)),
        param("rate_max", "m/s", RATE_MAX_DEFAULT,
              "Bellow rate limit, |actual rate| <= rate_max (saturating, > 0)",
              valid=Range(gt=0, finite=True)),
        param("sigma_Pa", PA_UNITS, 0.0, "Std of the Gaussian sensor noise added to Pa",
              size=5, valid=Range(ge=0, finite=True)),
        param("seed", "1", 0, "Sensor noise generator seed (>= 0)", type=Type.INTEGER,
              valid=Range(ge=0)),
    )

    def initial_state(self, params: Mapping[str, Any]) -> State:
        state = super().initial_state(params)
        state.update(v=np.zeros(6), step=0, noise=self._draw(params, 0))
        return state

    @staticmethod
    def _draw(params: Mapping[str, Any], step: int) -> np.ndarray:
        """Standard normal sample (5,) for step index ``step``; zeros when noise is off."""
        if not np.any(np.asarray(params["sigma_Pa"]) > 0):
            return np.zeros(5)
        return noise.gauss_vector(int(params["seed"]), int(step), 5)

    @staticmethod
    def command(inputs: Mapping[str, Any], params: Mapping[str, Any]) -> np.ndarray:
        """Rate-limited command u (m/s)."""
        r = params["rate_max"]
        return np.clip(inputs["qdot"], -r, r)

    def actual_rate(self, state: State, inputs: Mapping[str, Any],
                    params: Mapping[str, Any]) -> np.ndarray:
        """Actual bellow rates at t_k (right limit), m/s: u for tau = 0, else the state v."""
        return self.command(inputs, params) if params["tau"] == 0 else state["v"]

    def outputs(self, t, state, inputs, params):
        rate = self.actual_rate(state, inputs, params)
        values = super().outputs(t, state, {"qdot": rate, "attitude": inputs["attitude"]},
                                 params)
        values["Pa_true"] = values["Pa"].copy()
        if np.any(np.asarray(params["sigma_Pa"]) > 0):
            values["Pa"] = values["Pa"] + params["sigma_Pa"] * state["noise"]
        return values

    def advance(self, t, h, state, inputs, params):
        kin, _ = self.kinematics(state["q"], inputs["attitude"], params)
        rate = self.actual_rate(state, inputs, params)
        u = self.command(inputs, params)
        tau = params["tau"]
        if tau == 0:
            q_free = state["q"] + h * u
            v_next = u.copy()
        else:
            one_minus_a = -np.expm1(-h / tau)      # 1 - exp(-h/tau), accurate for h << tau
            dv = state["v"] - u
            q_free = state["q"] + h * u + dv * (tau * one_minus_a)
            v_next = u + dv * (1.0 - one_minus_a)
        q_next = np.clip(q_free, params["q_min"], params["q_max"])
        hit = q_next != q_free
        if tau > 0:
            v_next = np.where(hit, 0.0, v_next)
        step = state["step"] + 1
        return {"q": q_next, "Pa_dot_prev": kin.J @ rate, "h_prev": float(h),
                "saturated": float(np.any(hit)), "v": v_next, "step": step,
                "noise": self._draw(params, step)}
