"""The arm's vibration modes about its initial equilibrium, by linearisation.

``modes(params)`` linearises one MuJoCo step (``mjd_transitionFD``, centred differences)
at the settled initial state with the set-points held, and returns each oscillatory mode's
frequency (Hz) and damping ratio, least damped first. Rigid-body modes of a free base
(zero frequency) are left out. ``python -m components.mujoco_robot.modes [name=value ...]``
prints them.
"""

from __future__ import annotations

import sys

import numpy as np

from .component import MujocoCabinRobot, _state_sig, import_mujoco

MIN_FREQUENCY = 1e-3  # Hz: below this a mode counts as a rigid-body (or drift) mode


def modes(params=None) -> list[tuple[float, float]]:
    """(frequency Hz, damping ratio) of each oscillatory mode, least damped first (one
    entry per complex-conjugate pair)."""
    mujoco = import_mujoco()
    cls = MujocoCabinRobot
    p = cls.make_params(params)
    plant = cls()
    model, data, settled = plant.simulation(p)
    sig = _state_sig()
    mujoco.mj_setState(model, data, settled[:mujoco.mj_stateSize(model, sig)], sig)
    mujoco.mj_forward(model, data)
    nx = 2 * model.nv + model.na
    A = np.zeros((nx, nx))
    mujoco.mjd_transitionFD(model, data, 1e-6, True, A, None, None, None)
    s = np.log(np.linalg.eigvals(A).astype(complex)) / model.opt.timestep
    found = []
    for root in s:
        f = abs(root) / (2 * np.pi)
        if root.imag > 0 and f > MIN_FREQUENCY:
            found.append((float(f), float(-root.real / abs(root))))
    return sorted(found, key=lambda fz: (fz[1], fz[0]))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    params = {}
    for item in argv:
        name, _, value = item.partition("=")
        params[name] = value if name == "base" else float(value)
    if "discs" in params:
        params["discs"] = int(params["discs"])
    for f, z in modes(params):
        print(f"{f:8.3f} Hz  zeta {z:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
