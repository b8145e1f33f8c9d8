"""The MJCF (MuJoCo XML) of the arm and its base, generated from the plant's parameters.

One function, :func:`mjcf`, turns the parameter record of
:class:`~components.mujoco_robot.component.MujocoCabinRobot` into MJCF text. The C FMU
writes the same text from the same parameters (``MujocoCabinRobot.c``, ``write_mjcf``)
and compiles it at initialization; the build also ships the text of the default
parameters in the FMU's ``resources/``, for a user to open in MuJoCo's own viewer.

The model (lengths m, masses kg, forces N, torques N m):

- ``base``: a box of half-sizes ``base_size`` and mass ``m0``, its CM at its origin; a
  ``freejoint`` (``base = "free"``), three slide joints (``"translation"``) or none
  (``"welded"``).
- The arm root sits at ``b0`` in the base frame. Section i (length ``L_i``, mass ``m_i``)
  is a chain of ``discs`` rigid discs ``s<i>d<k>``, each ``L_i / discs`` above the previous
  one at rest. A disc hangs from the previous one by a slide joint along its axis
  (elongation) and a ball joint at the middle of the segment between them (bending and
  twist; the midpoint makes the chain of segments a tangent polygon of a constant-curvature
  arc). The springs are per section, spread over its joints in series: each joint has
  ``discs`` times the section's stiffness and damping, so the modes do not depend on the
  discretisation. Each disc body is one segment of the section: it carries ``m_i / discs``
  at the segment's middle (so the section's CM is at half its length, as the
  constant-curvature model has it), with the inertia of a thin disc of radius
  ``disc_radius``.
- Bellow j of section i is a spatial tendon through one site per disc at radius ``d``,
  at 90, 210 and 330 degrees about the section axis (bellows 1, 2, 3 of the section; the
  layout of the constant-curvature model). Section 2's bellows start on the last disc of
  section 1. Its length is the measured bellow length ``q``.
- Each bellow is driven by a position servo on its tendon, force
  ``kp (set-point - q) - kv q_dot``, the set-point in ``[q_min, q_max]``.
- Zero gravity (in-cabin), contacts off, ``implicitfast`` at ``timestep``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

BELLOW_ANGLES_DEG = (90.0, 210.0, 330.0)
BASES = ("free", "translation", "welded")


def num(x: float) -> str:
    """A float as MJCF text: its repr, the shortest text that reads back to the same double
    (the C twin's ``py_repr``)."""
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(num(x) for x in xs)


def bellow_site(section: int, bellow: int, disc: int) -> str:
    """Name of bellow ``bellow`` (1..3) of section ``section``'s site on disc ``disc``."""
    return f"b{section}{bellow}_{disc}"


def mjcf(p: Mapping[str, Any]) -> str:
    """The MJCF text for parameters ``p`` (the component's parameter record, SI units)."""
    import math

    n = int(p["discs"])
    d = float(p["d"])
    lengths = (float(p["L1"]), float(p["L2"]))
    masses = (float(p["m1"]), float(p["m2"]))
    sx, sy, sz = (float(v) for v in p["base_size"])
    m0 = float(p["m0"])
    b0 = [float(v) for v in p["b0"]]
    r = float(p["disc_radius"])
    angles = [math.radians(a) for a in BELLOW_ANGLES_DEG]
    # the base as a uniform box: I = m (b^2 + c^2) / 3 for half-sizes b, c
    inertia = (m0 * (sy * sy + sz * sz) / 3, m0 * (sx * sx + sz * sz) / 3,
               m0 * (sx * sx + sy * sy) / 3)
    out: list[str] = []
    w = out.append
    w('<mujoco model="MujocoCabinRobot">')
    w(f'  <option timestep="{num(p["timestep"])}" gravity="0 0 0" integrator="implicitfast">')
    w('    <flag contact="disable"/>')
    w('  </option>')
    w('  <worldbody>')
    w('    <body name="base" pos="0 0 0">')
    if p["base"] == "free":
        w('      <freejoint name="base"/>')
    elif p["base"] == "translation":
        for axis, vec in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")):
            w(f'      <joint name="base_{axis}" type="slide" axis="{vec}"/>')
    w(f'      <inertial pos="0 0 0" mass="{num(m0)}" diaginertia="{_vec(*inertia)}"/>')
    w(f'      <geom name="base" type="box" size="{_vec(sx, sy, sz)}" mass="0"'
      ' rgba="0.6 0.6 0.65 1"/>')
    for j, a in enumerate(angles, start=1):
        x, y = d * math.cos(a), d * math.sin(a)
        w(f'      <site name="{bellow_site(1, j, 0)}" pos="{_vec(b0[0] + x, b0[1] + y, b0[2])}"'
          ' size="0.004"/>')
    indent = "      "
    closes = 0
    for sec in (1, 2):
        seg = lengths[sec - 1] / n
        m_disc = masses[sec - 1] / n
        i_rad, i_ax = m_disc * r * r / 4, m_disc * r * r / 2
        k_ax, c_ax = n * float(p["k_axial"]), n * float(p["c_axial"])
        k_b, c_b = n * float(p["k_bend"]), n * float(p["c_bend"])
        for k in range(1, n + 1):
            pos = (b0[0], b0[1], b0[2] + seg) if (sec, k) == (1, 1) else (0.0, 0.0, seg)
            w(f'{indent}<body name="s{sec}d{k}" pos="{_vec(*pos)}">')
            indent += "  "
            closes += 1
            w(f'{indent}<joint name="s{sec}d{k}_slide" type="slide" axis="0 0 1"'
              f' stiffness="{num(k_ax)}" damping="{num(c_ax)}"/>')
            w(f'{indent}<joint name="s{sec}d{k}_ball" type="ball" pos="0 0 {num(-seg / 2)}"'
              f' stiffness="{num(k_b)}" damping="{num(c_b)}"/>')
            w(f'{indent}<inertial pos="0 0 {num(-seg / 2)}" mass="{num(m_disc)}"'
              f' diaginertia="{_vec(i_rad, i_rad, i_ax)}"/>')
            w(f'{indent}<geom type="cylinder" size="{_vec(r, 0.002)}" mass="0"'
              f' rgba="0.85 0.55 0.2 1"/>')
            for j, a in enumerate(angles, start=1):
                w(f'{indent}<site name="{bellow_site(sec, j, k)}"'
                  f' pos="{_vec(d * math.cos(a), d * math.sin(a), 0.0)}" size="0.004"/>')
            if (sec, k) == (2, n):
                w(f'{indent}<site name="tip" pos="0 0 0" size="0.006"/>')
    for _ in range(closes):
        indent = indent[:-2]
        w(f'{indent}</body>')
    w('    </body>')
    w('  </worldbody>')
    w('  <tendon>')
    for sec in (1, 2):
        for j in (1, 2, 3):
            w(f'    <spatial name="q{sec}{j}" width="0.003">')
            for k in range(n + 1):
                # section 2's bellows start on section 1's last disc
                site = bellow_site(1, j, n) if (sec, k) == (2, 0) else bellow_site(sec, j, k)
                w(f'      <site site="{site}"/>')
            w('    </spatial>')
    w('  </tendon>')
    w('  <actuator>')
    for sec in (1, 2):
        for j in (1, 2, 3):
            w(f'    <position name="q{sec}{j}" tendon="q{sec}{j}" kp="{num(p["kp"])}"'
              f' kv="{num(p["kv"])}" ctrlrange="{_vec(p["q_min"], p["q_max"])}"/>')
    w('  </actuator>')
    w('</mujoco>')
    return "\n".join(out) + "\n"
