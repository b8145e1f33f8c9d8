from .component import CabinRobot

__all__ = ["CabinRobot"]
