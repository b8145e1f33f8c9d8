"""MujocoCabinRobot: the floating base and the 2-section, 6-bellow arm as a MuJoCo model.

The readable reference of the native FMU (``MujocoCabinRobot.c``, which links MuJoCo's C
library and repeats these steps call for call, so both give the same doubles). The model
itself, generated from the parameters, is described in :mod:`.mjcf`.

Per communication step ``[t_k, t_k + h]`` (``h`` a whole number of physics steps of
``timestep``), with ``qdot`` the commanded bellow rates (m/s) held over the step:

- every physics step of length ``dt`` moves the bellow set-points,
  ``s <- clip(s + dt qdot, q_min, q_max)``, and advances MuJoCo one step with the servos
  driving towards ``s`` (``mj_step2`` then ``mj_step1``, so the position and velocity
  stages are current for the outputs at the step's end);
- ``saturated`` is 1 when a set-point was clipped during the step.

No output depends on ``qdot`` within a step (no direct feedthrough), and there is no
``Pa_dot``: the arm is dynamic, so a pose rate that answers the command of the same instant
does not exist. Outputs at ``t_k`` (inertial frame, m, rad, s, N):

- ``Pa``: the tip pose ``[x, y, z, alpha1, alpha2]``, the tip being the centre of the last
  disc and ``n`` its axis, ``alpha1 = atan2(ny, nx)``, ``alpha2 = atan2(nz, hypot(nx, ny))``
  (the constant-curvature plant's definition), plus ``sigma_Pa`` times a seeded standard
  normal sample (``components.noise``); ``Pa_true`` is the same pose without the noise;
- ``q``: the measured bellow (tendon) lengths; ``q_set`` the servo set-points;
- ``r0``: the base CM; ``base_quat``: the base attitude as a unit quaternion (w, x, y, z);
- ``v_tip`` and ``w_tip``: the tip's linear (m/s) and angular (rad/s) velocity;
- ``bellow_force``: each servo's force ``kp (s - q) - kv q_dot`` (N, > 0 extends);
- ``cm``: the CM of the whole system (constant for a free base: momentum is conserved);
- ``backbone`` and ``bellow_lines``: the disc centres and each bellow's sites, resampled at
  11 stations per section (linear interpolation along the disc index), for the 3D scene.

Initial state: MuJoCo's model is compiled and the arm settles to the static equilibrium in
which its bellows measure ``q0`` (the initial bellow lengths, as in the constant-curvature
plant): the set-points start at ``q0`` and an integral action moves them until the
measured lengths agree, while the damping is raised five-fold and the base is held (its
velocity damped). Then the damping is restored, every velocity is zeroed and the base is
moved so that the system CM is at the origin (a free or translating base; a welded base
stays at the origin). The settled state is cached per parameter set.

State: the set-points ``s`` (6, m), ``saturated``, and MuJoCo's integration state
(``mj_getState`` with :data:`STATE_SIG`: time, qpos, qvel, act, warm start, ctrl) padded to
:data:`MJ_STATE_MAX` doubles, so that an FMU state has one size for every discretisation.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from components import noise
from components.contract import (
    Component,
    Range,
    State,
    Type,
    inp,
    out,
    param,
)
from components.pose import PA_UNITS
from components.robot.plant import Q0_PAPER

from . import library
from .library import INSTALL_HINT, MujocoMissing
from .mjcf import BASES, mjcf

STATIONS = 11          # backbone and bellow stations per section, both ends included
DISCS_MAX = 20         # the largest discretisation an FMU state has room for
MJ_STATE_MAX = 1024    # doubles of MuJoCo state an FMU state holds (discs <= DISCS_MAX)
SETTLE_DAMPING = 5.0   # damping factor while the arm settles to its initial equilibrium
SETTLE_BASE_DAMPING = 1e4  # N s/m (and N m s/rad) on the base dofs while it settles
SETTLE_STEPS_MAX = 20000   # physics steps at most
SETTLE_QVEL = 1e-9     # settled when every |qvel| is below this (m/s, rad/s)
SETTLE_Q = 1e-10       # m: ... and every bellow is this close to q0
SETTLE_GAIN = 0.02     # per physics step: integral gain from bellow error to set-point
_XYZ = ("m", "m", "m")


def _state_sig():
    import mujoco

    S = mujoco.mjtState
    return int(S.mjSTATE_FULLPHYSICS | S.mjSTATE_WARMSTART | S.mjSTATE_CTRL)


def import_mujoco():
    """The ``mujoco`` Python bindings, or :class:`MujocoMissing` saying what to install."""
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoMissing(f"MujocoCabinRobot needs MuJoCo: {INSTALL_HINT}") from exc
    return mujoco


_NO_RATE = ("a dynamic arm has no pose rate that answers the command of the same instant, so "
            "the paper formulation (ZnnController, fed the plant's Pa_dot and Pa_ddot) cannot "
            "run on it; use CausalZnnController, which estimates the rates from Pa and q")


class MujocoCabinRobot(Component):
    fmu_name = "MujocoCabinRobot"
    fmu_description = ("Space in-cabin robot simulated by MuJoCo: a floating base and a "
                       "2-section arm of rigid discs with elastic joints, its 6 bellows "
                       "tendons on position servos")
    absent_ports = {"Pa_dot": _NO_RATE, "Pa_ddot": _NO_RATE}  # the scenario checks say why
    native_constants = {"STATIONS": STATIONS, "DISCS_MAX": DISCS_MAX,
                        "MJ_STATE_MAX": MJ_STATE_MAX, "SETTLE_DAMPING": SETTLE_DAMPING,
                        "SETTLE_BASE_DAMPING": SETTLE_BASE_DAMPING,
                        "SETTLE_STEPS_MAX": SETTLE_STEPS_MAX, "SETTLE_QVEL": SETTLE_QVEL,
                        "SETTLE_Q": SETTLE_Q, "SETTLE_GAIN": SETTLE_GAIN}
    ports = (
        inp("qdot", "m/s", 0.0, "Commanded bellow rates, integrated to the servo set-points",
            size=6),
        out("Pa", PA_UNITS, "Measured tip pose [x, y, z, alpha1, alpha2] (with the noise "
            "sigma_Pa)", size=5),
        out("Pa_true", PA_UNITS, "True tip pose [x, y, z, alpha1, alpha2]", size=5),
        out("q", "m", "Measured bellow lengths q11..q23 (tendon lengths)", size=6),
        out("q_set", "m", "Bellow servo set-points", size=6),
        out("r0", _XYZ, "Base CM in the inertial frame", size=3),
        out("base_quat", "1", "Base attitude, unit quaternion (w, x, y, z)", size=4),
        out("v_tip", "m/s", "Tip linear velocity", size=3),
        out("w_tip", "rad/s", "Tip angular velocity", size=3),
        out("bellow_force", "N", "Servo force per bellow, kp (s - q) - kv q_dot (> 0 extends)",
            size=6),
        out("cm", _XYZ, "CM of the whole system (base and arm)", size=3),
        out("backbone", "m",
            f"Disc centres, {STATIONS} stations per section, as x1,y1,z1,x2,...",
            size=2 * STATIONS * 3),
        out("bellow_lines", "m", f"Each bellow's sites, {STATIONS} stations per section, "
            "bellow q11 first, as x1,y1,z1,x2,...", size=6 * STATIONS * 3),
        out("saturated", "1", "1 if a set-point hit q_min or q_max in the step that ended here"),
        param("discs", "1", 5, f"Discs per section (2..{DISCS_MAX})", type=Type.INTEGER,
              valid=Range(ge=2, le=DISCS_MAX)),
        param("d", "m", 0.05, "Bellow distance from the section axis",
              valid=Range(gt=0, finite=True)),
        param("L1", "m", 0.2, "Section 1 length at rest (straight, springs relaxed)",
              valid=Range(gt=0, finite=True)),
        param("L2", "m", 0.2, "Section 2 length at rest", valid=Range(gt=0, finite=True)),
        param("m0", "kg", 5.0, "Base mass", valid=Range(gt=0, finite=True)),
        param("m1", "kg", 0.5, "Section 1 mass (spread over its discs)",
              valid=Range(gt=0, finite=True)),
        param("m2", "kg", 0.5, "Section 2 mass", valid=Range(gt=0, finite=True)),
        param("base_size", "m", 0.1, "Base box half-sizes", size=3,
              valid=Range(gt=0, finite=True)),
        param("b0", "m", (0.0, 0.0, 0.1), "Base CM to arm root, base frame", size=3,
              valid=Range(finite=True)),
        param("disc_radius", "m", 0.06, "Disc radius (inertia and drawing)",
              valid=Range(gt=0, finite=True)),
        param("k_axial", "N/m", 50.0, "Axial stiffness of a section",
              valid=Range(ge=0, finite=True)),
        param("c_axial", "N*s/m", 0.5, "Axial damping of a section",
              valid=Range(ge=0, finite=True)),
        param("k_bend", "N*m/rad", 2.0, "Bending and twist stiffness of a section",
              valid=Range(ge=0, finite=True)),
        param("c_bend", "N*m*s/rad", 0.04, "Bending and twist damping of a section",
              valid=Range(ge=0, finite=True)),
        param("kp", "N/m", 10000.0, "Bellow servo stiffness", valid=Range(gt=0, finite=True)),
        param("kv", "N*s/m", 40.0, "Bellow servo damping", valid=Range(ge=0, finite=True)),
        param("q0", "m", Q0_PAPER, "Initial bellow set-points", size=6,
              valid=Range(gt="q_min", lt="q_max")),
        param("q_min", "m", 0.12, "Lower set-point limit (saturating)",
              valid=Range(gt=0, finite=True)),
        param("q_max", "m", 0.28, "Upper set-point limit (saturating)",
              valid=Range(gt="q_min", finite=True)),
        param("base", "1", "free", "Base joint", type=Type.STRING, choices=BASES),
        param("timestep", "s", 1e-3, "MuJoCo step (the communication step is a multiple)",
              valid=Range(gt=0, finite=True)),
        param("sigma_Pa", PA_UNITS, 0.0, "Std of the Gaussian sensor noise added to Pa",
              size=5, valid=Range(ge=0, finite=True)),
        param("seed", "1", 0, "Sensor noise generator seed (>= 0)", type=Type.INTEGER,
              valid=Range(ge=0)),
    )

    @classmethod
    def native_build(cls) -> dict[str, Any]:
        """What the native FMU needs beyond its C files (read by the native build): MuJoCo's
        headers and library (linked, and shipped beside the binary), the MJCF of the default
        parameters (``resources/``) and MuJoCo's license (``documentation/``)."""
        return {"include_dirs": [library.include_dir()],
                "libraries": [library.shared_library()],
                "platforms": ["linux64"],
                "resources": {f"{cls.fmu_name}.xml": mjcf(cls.default_params()).encode()},
                "documentation": library.license_texts()}

    def __init__(self) -> None:
        self._sim: tuple | None = None   # (parameter key, MjModel, MjData, settled state)
        self._loaded: bytes | None = None  # the state MjData holds after mj_step1

    # --- MuJoCo ---------------------------------------------------------------------------
    @staticmethod
    def _key(params: Mapping[str, Any]) -> tuple:
        return tuple((k, v.tobytes() if isinstance(v, np.ndarray) else v)
                     for k, v in sorted(params.items()) if k not in ("sigma_Pa", "seed"))

    def simulation(self, params: Mapping[str, Any]):
        """(MjModel, MjData, settled MuJoCo state) for ``params``, built once per set."""
        key = self._key(params)
        if self._sim is None or self._sim[0] != key:
            mujoco = import_mujoco()
            model = mujoco.MjSpec.from_string(mjcf(params)).compile()
            data = mujoco.MjData(model)
            settled = self._settle(mujoco, model, data, params)
            self._sim = (key, model, data, settled)
            self._loaded = None
        return self._sim[1], self._sim[2], self._sim[3]

    @staticmethod
    def _settle(mujoco, model, data, params) -> np.ndarray:
        """The initial equilibrium at set-points q0 (see the module docstring)."""
        damping = model.dof_damping.copy()
        kv = model.actuator_biasprm[:, 2].copy()
        n_base = 0 if params["base"] == "welded" else (6 if params["base"] == "free" else 3)
        model.dof_damping[:] = damping * SETTLE_DAMPING
        model.dof_damping[:n_base] = SETTLE_BASE_DAMPING
        model.actuator_biasprm[:, 2] = kv * SETTLE_DAMPING
        q0 = np.asarray(params["q0"], dtype=float)
        lo, hi = params["q_min"], params["q_max"]
        data.ctrl[:] = q0
        for _ in range(SETTLE_STEPS_MAX):
            mujoco.mj_step(model, data)
            # integral action on the set-points until the bellows measure q0
            error = q0 - data.ten_length
            data.ctrl[:] = np.minimum(np.maximum(data.ctrl + SETTLE_GAIN * error, lo), hi)
            if np.max(np.abs(data.qvel)) < SETTLE_QVEL and np.max(np.abs(error)) < SETTLE_Q:
                break
        model.dof_damping[:] = damping
        model.actuator_biasprm[:, 2] = kv
        data.qvel[:] = 0.0
        data.qacc_warmstart[:] = 0.0
        data.time = 0.0
        if n_base:
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            cm = data.subtree_com[0].copy()
            data.qpos[:3] -= cm
        sig = _state_sig()
        state = np.zeros(MJ_STATE_MAX)
        size = mujoco.mj_stateSize(model, sig)
        mujoco.mj_getState(model, data, state[:size], sig)
        return state

    def _load(self, mujoco, model, data, mj_state: np.ndarray) -> None:
        """Make ``data`` hold ``mj_state`` with its position and velocity stages current."""
        key = mj_state.tobytes()
        if self._loaded != key:
            sig = _state_sig()
            mujoco.mj_setState(model, data, mj_state[:mujoco.mj_stateSize(model, sig)], sig)
            mujoco.mj_step1(model, data)
            self._loaded = key

    # --- the component contract -------------------------------------------------------------
    def initial_state(self, params: Mapping[str, Any]) -> State:
        model, _, settled = self.simulation(params)
        ctrl = settled[self._ctrl_slice(model)].copy()  # the set-points that hold q0
        return {"s": ctrl, "saturated": 0.0, "mj": settled.copy(), "step": 0}

    @staticmethod
    def _ctrl_slice(model) -> slice:
        """Where ctrl sits in the MuJoCo state of :data:`STATE_SIG` (it is the last part)."""
        mujoco = import_mujoco()
        end = mujoco.mj_stateSize(model, _state_sig())
        return slice(end - model.nu, end)

    def outputs(self, t, state, inputs, params):
        mujoco = import_mujoco()
        model, data, _ = self.simulation(params)
        self._load(mujoco, model, data, state["mj"])
        tip = data.site("tip")
        axis = tip.xmat.reshape(3, 3)[:, 2]
        pa_true = np.array([*tip.xpos, np.arctan2(axis[1], axis[0]),
                            np.arctan2(axis[2], np.hypot(axis[0], axis[1]))])
        pa = pa_true.copy()
        sigma = np.asarray(params["sigma_Pa"], dtype=float)
        if np.any(sigma > 0):
            pa += sigma * noise.gauss_vector(int(params["seed"]), int(state["step"]), 5)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, tip.id, vel, 0)
        q = data.ten_length.copy()
        force = params["kp"] * (state["s"] - q) - params["kv"] * data.ten_velocity
        n = int(params["discs"])
        centres, lines = self._stations(model, data, n, params["b0"])
        return {
            "Pa": pa, "Pa_true": pa_true, "q": q, "q_set": state["s"].copy(),
            "r0": data.body("base").xpos.copy(), "base_quat": data.body("base").xquat.copy(),
            "v_tip": vel[3:].copy(), "w_tip": vel[:3].copy(), "bellow_force": force,
            "cm": data.subtree_com[0].copy(), "backbone": centres, "bellow_lines": lines,
            "saturated": state["saturated"],
        }

    @staticmethod
    def _stations(model, data, n: int, b0) -> tuple[np.ndarray, np.ndarray]:
        """Disc centres and bellow sites at STATIONS points per section, flattened (m)."""
        base = data.body("base")
        rb = np.zeros(3)
        mujoco_mul = import_mujoco().mju_mulMatVec
        mujoco_mul(rb, base.xmat.reshape(3, 3), np.asarray(b0, dtype=float))
        root = base.xpos + rb
        centres, lines = [], [[] for _ in range(6)]
        frac = np.arange(STATIONS) * n / (STATIONS - 1)
        lo = np.minimum(np.floor(frac).astype(int), n - 1)
        w = (frac - lo)[:, None]
        for sec in (1, 2):
            chain = [data.xpos[model.body(f"s{sec}d{k}").id] for k in range(1, n + 1)]
            start = root if sec == 1 else data.xpos[model.body(f"s1d{n}").id]
            pts = np.vstack([start, *chain])
            centres.append(pts[lo] * (1 - w) + pts[lo + 1] * w)
            for j in (1, 2, 3):
                first = f"b1{j}_0" if sec == 1 else f"b1{j}_{n}"
                sites = [data.site(first).xpos] + [data.site(f"b{sec}{j}_{k}").xpos
                                                   for k in range(1, n + 1)]
                sp = np.vstack(sites)
                lines[3 * (sec - 1) + j - 1] = sp[lo] * (1 - w) + sp[lo + 1] * w
        return np.concatenate(centres).reshape(-1), np.concatenate(lines).reshape(-1)

    def advance(self, t, h, state, inputs, params):
        mujoco = import_mujoco()
        model, data, _ = self.simulation(params)
        self._load(mujoco, model, data, state["mj"])
        dt = float(params["timestep"])
        n_sub = int(round(h / dt))
        if n_sub < 1 or abs(n_sub * dt - h) > 1e-9 * h:
            raise ValueError(f"the step h = {h!r} s is not a whole number of "
                             f"timestep = {dt!r} s")
        lo, hi = params["q_min"], params["q_max"]
        s = state["s"].copy()
        qdot = np.asarray(inputs["qdot"], dtype=float)
        hit = False
        for _ in range(n_sub):
            free = s + dt * qdot
            s = np.minimum(np.maximum(free, lo), hi)
            hit |= bool(np.any(s != free))
            data.ctrl[:] = s
            mujoco.mj_step2(model, data)
            mujoco.mj_step1(model, data)
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            raise FloatingPointError(f"MuJoCo diverged (bad qacc) in the step from t = {t} s")
        sig = _state_sig()
        mj = np.zeros(MJ_STATE_MAX)
        mujoco.mj_getState(model, data, mj[:mujoco.mj_stateSize(model, sig)], sig)
        self._loaded = mj.tobytes()
        return {"s": s, "saturated": float(hit), "mj": mj, "step": state["step"] + 1}
