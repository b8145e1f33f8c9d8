from .component import ModelBasedController

__all__ = ["ModelBasedController"]
