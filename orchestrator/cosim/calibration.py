"""Model-free J(0): drive each bellow of a plant through its ports and measure dPa.

"The initial value of the Jacobian matrix J(0) can be computed as J_i(0) = dPa_i/dq by
driving each actuator independently" (paper, Simulation results). This works on any unit
with ``qdot`` inputs and ``Pa`` outputs (the paper's arm: ``qdot[1..6]``, ``Pa[1..5]``;
the scenario checks match the widths to the controller's J0): for each bellow j it commands
``qdot_j = +-delta/h`` for one step, reads Pa, and restores the saved state. A plant that
cannot save and restore its state (``canGetAndSetFMUstate``) cannot be calibrated without
being changed by it (its clock and any internal dynamics would move on): give ``J0`` as a
controller parameter instead. The model's internals are never called.

When the plant also reports its bellow lengths ``q[1..6]``, the difference quotient uses the
*measured* change of bellow j rather than the commanded ``delta``: a plant whose bellows lag
the command (a pneumatic time constant) moves less than commanded in one step, and dividing
by the command would underestimate J by that factor.

A dynamic plant (an elastic arm on position servos, such as MujocoCabinRobot) has barely
started to move one step after the command: its pose then reflects inertia, not the static
map. ``settle`` (s) holds the command at zero for that long after the step, so the arm comes
to rest at its new set-point before Pa and q are read. Its bellows are coupled through the
structure (driving one moves the others a little), so with every q measured, J solves
``dPa = J dQ`` over all the experiments together (dQ: the measured changes of every bellow,
one column per experiment) rather than dividing by the driven bellow's change alone; on a
plant where the other bellows do not move this is the same per-column quotient.
"""

from __future__ import annotations

import numpy as np

from orchestrator.cosim.units import Unit, UnitError


def calibrate_jacobian(plant: Unit, t: float, h: float = 1e-3, delta: float = 1e-4,
                       settle: float = 0.0) -> np.ndarray:
    """Central-difference estimate of dPa/dq (len(Pa) x len(qdot), 5x6 for the paper's arm;
    m/m and rad/m) at time t (s).

    ``delta`` (m) is the bellow perturbation, ``settle`` (s) the time the plant is left to
    come to rest after it, with qdot = 0. The plant is left in the state it was in, with
    qdot set back to zero.
    """
    qdot_vr = plant.vrs(plant.port_names("qdot"))
    pa_vr = plant.vrs(plant.port_names("Pa"))
    q_names = plant.port_names("q")
    q_vr = plant.vrs(q_names) if len(q_names) == len(qdot_vr) else None
    n_in = len(qdot_vr)
    if not plant.can_get_state:
        raise UnitError(plant.name, "J(0) calibration", "not possible", t,
                        "the plant cannot save and restore its state "
                        "(canGetAndSetFMUstate=false); give the controller's J0 instead")
    hold = int(round(settle / h))
    saved = plant.get_state()
    dPa = np.zeros((len(pa_vr), n_in))
    dQ = np.zeros((n_in, n_in))  # column j: every bellow's measured change, bellow j driven
    for j in range(n_in):
        readings, moved = [], []
        for sign in (1.0, -1.0):
            rate = np.zeros(n_in)
            rate[j] = sign * delta / h
            plant.set_real(qdot_vr, rate)
            plant.do_step(t, h)
            plant.set_real(qdot_vr, np.zeros(n_in))
            for k in range(1, hold + 1):
                plant.do_step(t + k * h, h)
            readings.append(plant.get_real(pa_vr).copy())
            if q_vr is not None:
                moved.append(plant.get_real(q_vr).copy())
            else:
                moved.append(np.eye(n_in)[j] * sign * delta)
            plant.set_state(saved)
        dq = moved[0][j] - moved[1][j]
        if not abs(dq) > 1e-3 * delta:
            raise UnitError(plant.name, "J(0) calibration", "failed", t,
                            f"bellow {j + 1} did not move (dq = {dq:g} m for a command of "
                            f"+-{delta:g} m)")
        dPa[:, j] = readings[0] - readings[1]
        dQ[:, j] = moved[0] - moved[1]
    plant.set_real(qdot_vr, np.zeros(n_in))
    if np.all(dQ == np.diag(np.diag(dQ))):
        return dPa / np.diag(dQ)  # the others did not move: the per-bellow quotient
    return np.linalg.solve(dQ.T, dPa.T).T
