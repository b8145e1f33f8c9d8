"""Components of the co-simulation: the contract, the models and the FMU adapter.

``REGISTRY`` maps each FMU model name to its component class (``"Path"`` ->
:class:`DesiredPath`: the Python class is named apart from :class:`pathlib.Path`).
"""

from components.broyden_controller import BroydenController
from components.cabin_robot import CabinRobot
from components.causal_znn_controller import CausalZnnController
from components.disturbance import Disturbance
from components.kalman_znn_controller import KalmanZnnController
from components.model_based_controller import ModelBasedController
from components.mujoco_robot import MujocoCabinRobot
from components.path import DesiredPath
from components.pneumatic_robot import PneumaticCabinRobot
from components.znn_controller import ZnnController

REGISTRY = {cls.fmu_name: cls for cls in (CabinRobot, ZnnController, DesiredPath, Disturbance,
                                           PneumaticCabinRobot, BroydenController,
                                           ModelBasedController, CausalZnnController,
                                           KalmanZnnController, MujocoCabinRobot)}

__all__ = ["REGISTRY", "CabinRobot", "ZnnController", "DesiredPath", "Disturbance",
           "PneumaticCabinRobot", "BroydenController", "ModelBasedController",
           "CausalZnnController", "KalmanZnnController", "MujocoCabinRobot"]
