from .component import PneumaticCabinRobot

__all__ = ["PneumaticCabinRobot"]
