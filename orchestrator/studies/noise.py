"""Why the causal ZNN loses the path under pose noise, and the loop's frequency response:
the figures and numbers of ``docs/noise.md``.

``python -m orchestrator.studies.noise --out docs/noise`` writes ``noise.json`` and the
PNG figures. The runs step the components' pure functions in a loop of their own (not
the master), so the estimator's input can be fed a different pose than the law's: that
separates what the noise does to the Jacobian update from what it does to the law.

Loop model of the margins (``loop_response``): the law is ``qdot = J^+ (Pd_dot + gamma
F(e))``, and with the estimate equal to the plant's J the loop is diagonal in the task
space, each axis ``L = gamma F'(0) h / (z - 1)`` (the bellows integrate the held command,
z = exp(j w h)) times the plant's response between the bellow lengths and the pose: 1
(the kinematic plant), a first-order bellow lag, or lightly damped modes; times the
optional command low-pass. Units: w in rad/s, h and tau in s.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from components import CausalZnnController, DesiredPath, KalmanZnnController, PneumaticCabinRobot
from components.robot.kinematics import ArmGeometry, forward

SIGMA = 1e-4  # m, rad: the pose noise on every element
H = 1e-3      # s
PSAF_SLOPE = 1.5 * (1.0 / np.tanh(1.5))  # F'(0) of PSAF at xi = 3: (xi/2) coth(xi/2)


# --- the loop's frequency response --------------------------------------------------------
def modes_response(w: np.ndarray, modes: Sequence[tuple[float, float, float]]) -> np.ndarray:
    """Pose per bellow length of a lightly damped arm, unit static gain: sum of
    ``weight wn^2 / (wn^2 - w^2 + 2 j zeta wn w)`` over ``modes`` = (f_n Hz, zeta, weight),
    the weights summing to 1."""
    s = 1j * w
    total = np.zeros_like(s)
    for fn, zeta, weight in modes:
        wn = 2 * np.pi * fn
        total = total + weight * wn**2 / (s**2 + 2 * zeta * wn * s + wn**2)
    return total


def mujoco_impulse(overrides: Mapping[str, Any] | None = None, seconds: float = 3.0,
                   delta: float = 1e-4) -> np.ndarray:
    """Impulse response (per step, unit static gain) of the MuJoCo arm's x position to its
    bellow set-points: a set-point step of ``delta`` (m) along J0^+ e_x from the settled
    start, the increments of x (true pose) over ``seconds`` divided by the final change.
    Measured on the plant (its Python twin), not derived from its model."""
    from components import MujocoCabinRobot
    from components.controllers import J0_DEFAULT

    plant = MujocoCabinRobot()
    p = plant.make_params(overrides)
    state = plant.initial_state(p)
    d = np.linalg.pinv(np.array(J0_DEFAULT).reshape(5, 6))[:, 0] * delta
    xs = []
    for k in range(int(round(seconds / H)) + 1):
        xs.append(plant.outputs(k * H, state, {"qdot": np.zeros(6)}, p)["Pa_true"][0])
        state = plant.advance(k * H, H, state, {"qdot": d / H if k == 0 else np.zeros(6)}, p)
    x = np.array(xs) - xs[0]
    return np.diff(x) / x[-1]


def impulse_response(w: np.ndarray, g: np.ndarray, h: float = H) -> np.ndarray:
    """DTFT of the impulse response g (one value per step; g[0] is the first step's) at
    the angular frequencies w (rad/s): the set-point step enters at the step after it."""
    k = np.arange(1, len(g) + 1)
    return np.exp(-1j * np.outer(w * h, k - 1)) @ g


def loop_response(w: np.ndarray, gain: float, h: float = H, tau: float = 0.0,
                  modes: Sequence[tuple[float, float, float]] = (),
                  command_cutoff: float = 0.0, impulse: np.ndarray | None = None) -> np.ndarray:
    """Open-loop response L(e^{j w h}) of one task axis: ``gain`` = gamma F'(0) (1/s);
    ``impulse``: a measured plant response (``mujoco_impulse``) in place of ``modes``."""
    z = np.exp(1j * w * h)
    L = gain * h / (z - 1)
    if tau > 0:
        L = L / (1 + 1j * w * tau)
    if modes:
        L = L * modes_response(w, modes)
    if impulse is not None:
        L = L * impulse_response(w, impulse, h)
    if command_cutoff > 0:
        b = -np.expm1(-2 * np.pi * command_cutoff * h)
        L = L * b * z / (z - (1 - b))  # qdot_k = qdot_{k-1} + b (v_k - qdot_{k-1})
    return L


def margins(w: np.ndarray, L: np.ndarray) -> dict[str, float | None]:
    """Crossover (rad/s) and phase margin (deg) at the first |L| = 1 from below; the gain
    margin (dB) at the first phase crossing of -180 deg (None where there is none)."""
    mag, phase = np.abs(L), np.unwrap(np.angle(L))
    out: dict[str, float | None] = {"crossover_rad_s": None, "phase_margin_deg": None,
                                    "phase_crossover_rad_s": None, "gain_margin_db": None,
                                    "peak_after_crossover": None}
    below = np.flatnonzero((mag[:-1] >= 1) & (mag[1:] < 1))
    if len(below):
        i = below[0]
        f = (mag[i] - 1) / (mag[i] - mag[i + 1])
        wc = w[i] + f * (w[i + 1] - w[i])
        ph = phase[i] + f * (phase[i + 1] - phase[i])
        out["crossover_rad_s"] = float(wc)
        out["phase_margin_deg"] = float(180 + np.degrees(ph))
        out["peak_after_crossover"] = float(mag[i + 1:].max()) if i + 1 < len(mag) else None
    cross = np.flatnonzero((phase[:-1] > -np.pi) & (phase[1:] <= -np.pi))
    if len(cross):
        i = cross[0]
        f = (phase[i] + np.pi) / (phase[i] - phase[i + 1])
        out["phase_crossover_rad_s"] = float(w[i] + f * (w[i + 1] - w[i]))
        m = mag[i] + f * (mag[i + 1] - mag[i])
        out["gain_margin_db"] = float(-20 * np.log10(m))
    return out


# --- closed-loop runs with the estimator's and the law's pose chosen apart -----------------
def run_loop(controller: Any, cparams: Mapping[str, Any], stop: float, *, seed: int = 0,
             sigma: float = SIGMA, law_noise: bool = True, estimator_noise: bool = True,
             tau: float = 0.0, record: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """The circle on PneumaticCabinRobot (tau s, noise sigma on every element of Pa) with
    ``controller``; the law reads the noisy pose when ``law_noise``, the estimator when
    ``estimator_noise`` (else the true pose FK(q)). Returns the time, the true position
    error (mm), the estimate J (n, 5, 6), the plant's J and the run's rates."""
    plant, path = PneumaticCabinRobot(), DesiredPath()
    pp = plant.make_params({"tau": tau, "sigma_Pa": np.full(5, sigma), "seed": seed})
    qp = path.make_params()
    cp = controller.make_params(cparams)
    ps, cs = plant.initial_state(pp), controller.initial_state(cp)
    geo, att = ArmGeometry(), np.zeros(3)
    n = int(round(stop / H))
    t_out, err, Js, Jtrue, pa_dot_true = [], [], [], [], []
    for k in range(n + 1):
        t = k * H
        po = plant.outputs(t, ps, {"qdot": np.zeros(6), "attitude": att}, pp)
        path_o = path.outputs(t, {}, {}, qp)
        kin = forward(po["q"], att, geo, jacobian=True)
        noisy, true = po["Pa"], kin.Pa
        base = {"Pd": path_o["Pd"], "Pd_dot": path_o["Pd_dot"], "zeta": np.zeros(5),
                "q": po["q"]}
        law_in = {**base, "Pa": noisy if law_noise else true}
        est_in = {**base, "Pa": noisy if estimator_noise else true}
        qdot = controller.outputs(t, cs, law_in, cp)["qdot"]
        e = np.linalg.norm(path_o["Pd"][:3] - true[:3]) * 1e3
        t_out.append(t)
        err.append(e)
        Js.append(cs["J"].copy())
        Jtrue.append(kin.J)
        pa_dot_true.append(kin.J @ qdot)
        if record is not None:
            record({"t": t, "state": cs, "inputs": est_in, "true": true, "qdot": qdot})
        if k == n or not np.isfinite(e) or e > 100:
            break
        cs = _advance_split(controller, t, cs, law_in, est_in, cp)
        ps = plant.advance(t, H, ps, {"qdot": qdot, "attitude": att}, pp)
    err = np.array(err)
    return {"t": np.array(t_out), "err_mm": err, "J": np.array(Js), "J_true": np.array(Jtrue),
            "Pa_dot_true": np.array(pa_dot_true),
            "rmse_mm": float(np.sqrt(np.mean(err**2))),
            "lost_at_s": _lost(np.array(t_out), err)}


def _advance_split(controller, t, cs, law_in, est_in, cp):
    """advance() with the estimator's pose; a command low-pass (KalmanZnnController) keeps
    the law's command, so it is recomputed from the law's pose."""
    new = controller.advance(t, H, cs, est_in, cp)
    if "qdot_f" in new and cp.get("command_cutoff", 0) > 0:
        new["qdot_f"] = controller.outputs(t, cs, law_in, cp)["qdot"]
    return new


def _lost(t: np.ndarray, err: np.ndarray, limit_mm: float = 10.0) -> float | None:
    over = np.flatnonzero(~(err <= limit_mm))
    return float(t[over[0]]) if len(over) else None


def rel_error(J: np.ndarray, Jt: np.ndarray) -> np.ndarray:
    return np.linalg.norm(J - Jt, axis=(1, 2)) / np.linalg.norm(Jt, axis=(1, 2))


def what_eq26_sees(stop: float = 3.0, seed: int = 0) -> dict[str, np.ndarray]:
    """The causal ZNN on the noisy plant: the rates its Eq. 26 update is fed (backward
    differences of the noisy Pa) beside the true ones, the measured bellow rate, and the
    size of each step's update of J."""
    rows: list[dict[str, Any]] = []
    ctrl = CausalZnnController()
    prev: dict[str, Any] = {}

    def record(r):
        y = r["inputs"]["Pa"]
        if prev:
            rows.append({"t": r["t"], "pa_dot": (y - prev["y"]) / H,
                         "pa_dot_true": (r["true"] - prev["true"]) / H,
                         "qdot_m": (r["inputs"]["q"] - prev["q"]) / H,
                         "dJ": np.linalg.norm(r["state"]["J"] - prev["J"]),
                         "J": np.linalg.norm(r["state"]["J"])})
        prev.update(y=y.copy(), true=r["true"].copy(), q=r["inputs"]["q"].copy(),
                    J=r["state"]["J"].copy())

    run_loop(ctrl, {}, stop, seed=seed, record=record)
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


# --- the study --------------------------------------------------------------------------------
def study(out: Path, stop: float = 20.0, seeds: Sequence[int] = (0, 1, 2)) -> dict[str, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    facts: dict[str, Any] = {"sigma": SIGMA, "h": H, "stop_s": stop, "seeds": list(seeds)}

    # 1. what the update sees
    seen = what_eq26_sees()
    pos = slice(0, 3)
    noise = np.linalg.norm(seen["pa_dot"][:, pos] - seen["pa_dot_true"][:, pos], axis=1)
    signal = np.linalg.norm(seen["pa_dot_true"][:, pos], axis=1)
    facts["eq26"] = {
        "rate_noise_rms_m_s": float(np.sqrt(np.mean(noise**2))),
        "rate_noise_predicted_m_s": float(np.sqrt(3 * 2) * SIGMA / H),
        "true_rate_rms_m_s": float(np.sqrt(np.mean(signal**2))),
        "qdot_m_rms_m_s": float(np.sqrt(np.mean(np.sum(seen["qdot_m"] ** 2, axis=1)))),
        "median_dJ_over_J_per_step": float(np.median(seen["dJ"] / seen["J"])),
    }
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].semilogy(seen["t"], noise, lw=0.3, label="|noise in the backward difference of Pa|")
    ax[0].semilogy(seen["t"], signal, lw=1.5, label="|true pose rate|")
    ax[0].set_ylabel("position rate (m/s)")
    ax[0].legend(loc="lower right", fontsize=8)
    ax[1].semilogy(seen["t"], seen["dJ"] / seen["J"], lw=0.3)
    ax[1].set_ylabel("|J_k+1 - J_k| / |J_k| per step")
    ax[1].set_xlabel("t (s)")
    fig.suptitle("Causal ZNN, sigma = 0.1 mm / 0.1 mrad: what Eq. 26 is fed")
    fig.tight_layout()
    fig.savefig(out / "eq26_input.png", dpi=110)
    plt.close(fig)

    # 2. which path of the noise breaks the loop: the law, the estimator, both
    causal, kalman = CausalZnnController(), KalmanZnnController()
    cases = {"causal: noise in both": (causal, {}, True, True),
             "causal: noise in the law only": (causal, {}, True, False),
             "causal: noise in Eq. 26 only": (causal, {}, False, True),
             "causal: update off (J = J0), noise in both": (causal, {"update_jacobian": False},
                                                            True, True),
             "causal, 5 Hz low-pass: noise in both": (causal, {"filter_cutoff": 5.0}, True,
                                                      True),
             "Kalman: noise in both": (kalman, {}, True, True),
             "Kalman: no noise": (kalman, {}, False, False),
             "causal: no noise": (causal, {}, False, False)}
    split: dict[str, Any] = {}
    traces = {}
    for name, (ctrl, cp, law_noise, est_noise) in cases.items():
        runs = [run_loop(ctrl, cp, stop, seed=s, law_noise=law_noise,
                         estimator_noise=est_noise) for s in seeds]
        split[name] = [{"seed": s, "rmse_mm": r["rmse_mm"] if r["lost_at_s"] is None else None,
                        "lost_at_s": r["lost_at_s"],
                        "J_rel_err_end": float(rel_error(r["J"][-1:], r["J_true"][-1:])[0])}
                       for s, r in zip(seeds, runs, strict=True)]
        traces[name] = runs[0]
    facts["split"] = split
    fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for name, r in traces.items():
        ax[0].semilogy(r["t"], np.maximum(r["err_mm"], 1e-4), lw=0.8, label=name)
        ax[1].semilogy(r["t"], rel_error(r["J"], r["J_true"]), lw=0.8, label=name)
    ax[0].axhline(10, color="k", lw=0.5, ls=":")
    ax[0].set_ylabel("true position error (mm)")
    ax[1].set_ylabel("|J_est - J(q)| / |J(q)|")
    ax[1].set_xlabel("t (s)")
    ax[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Circle, PneumaticCabinRobot tau = 0, seed {seeds[0]}")
    fig.tight_layout()
    fig.savefig(out / "noise_paths.png", dpi=110)
    plt.close(fig)

    facts["loops"] = loops_figure(out, plt)

    (out / "noise.json").write_text(json.dumps(facts, indent=1, default=float) + "\n")
    return facts


def loops_figure(out: Path, plt) -> dict[str, Any]:
    """Bode plot of the open loop (one task axis) on the kinematic plant, the 20 ms lag and
    the MuJoCo arm's measured response at three damping ratios; margins of each."""
    from orchestrator.studies.compare.damping import DAMPING_DEFAULTS, damping_scale

    w = np.logspace(-1, np.log10(np.pi / H) - 1e-3, 3000)
    loops: dict[str, dict[str, Any]] = {"gamma 5, kinematic": dict(gain=5 * PSAF_SLOPE),
                                        "gamma 5, 20 ms lag": dict(gain=5 * PSAF_SLOPE,
                                                                   tau=0.02)}
    facts: dict[str, Any] = {}
    for zeta in (0.15, 0.05, 0.8):
        scale, reached, freq = damping_scale(zeta)
        g = mujoco_impulse({k: v * scale for k, v in DAMPING_DEFAULTS.items()})
        facts[f"MuJoCo zeta {zeta:g}"] = {"damping_scale": scale, "zeta_reached": reached,
                                         "mode_hz": freq,
                                         "overshoot": float(np.cumsum(g).max() - 1)}
        loops[f"gamma 5, MuJoCo arm, zeta {zeta:g}"] = dict(gain=5 * PSAF_SLOPE, impulse=g)
        if zeta == 0.05:
            loops["gamma 2, MuJoCo arm, zeta 0.05"] = dict(gain=2 * PSAF_SLOPE, impulse=g)
    fig, ax = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for name, kw in loops.items():
        L = loop_response(w, **kw)
        facts[name] = margins(w, L)
        ax[0].loglog(w / (2 * np.pi), np.abs(L), label=name)
        ax[1].semilogx(w / (2 * np.pi), np.degrees(np.unwrap(np.angle(L))), label=name)
    ax[0].axhline(1, color="k", lw=0.5)
    ax[1].axhline(-180, color="k", lw=0.5)
    ax[0].set_ylabel("|L|")
    ax[1].set_ylabel("phase (deg)")
    ax[1].set_xlabel("frequency (Hz)")
    ax[1].set_ylim(-540, -60)
    ax[0].legend(fontsize=7)
    fig.suptitle("Open loop of one task axis, x (J estimate = the static J)")
    fig.tight_layout()
    fig.savefig(out / "loop_bode.png", dpi=110)
    plt.close(fig)
    return facts


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/noise"))
    ap.add_argument("--stop", type=float, default=20.0, help="s")
    ap.add_argument("--only-loops", action="store_true",
                    help="recompute only the frequency responses (into noise.json)")
    args = ap.parse_args(argv)
    if args.only_loops:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        facts = json.loads((args.out / "noise.json").read_text())
        facts["loops"] = loops_figure(args.out, plt)
        (args.out / "noise.json").write_text(json.dumps(facts, indent=1, default=float) + "\n")
    else:
        facts = study(args.out, args.stop)
    print(json.dumps(facts, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
