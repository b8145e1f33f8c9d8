from .component import Disturbance

__all__ = ["Disturbance"]
