from .component import KalmanZnnController

__all__ = ["KalmanZnnController"]
