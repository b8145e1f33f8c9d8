from components.mujoco_robot.component import MujocoCabinRobot

__all__ = ["MujocoCabinRobot"]
