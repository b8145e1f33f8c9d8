"""CabinRobot: the ideal plant as an FMU model (the physics is ``components.robot``)."""

from __future__ import annotations

from components.robot.plant import ArmPlant


class CabinRobot(ArmPlant):
    fmu_name = "CabinRobot"
    fmu_description = ("Space in-cabin robot: floating base (CM conserved) with a 2-section, "
                       "6-bellow constant-curvature pneumatic arm (Wang et al. 2023, Eqs. 1-16)")
