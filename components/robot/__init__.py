"""The robot's physics, shared by the models that need it: the arm kinematics (Eqs. 1-17)
and the ideal plant (``ArmPlant``). No FMI here; see ``components/cabin_robot/README.md``
for the equations."""
