from .component import BroydenController

__all__ = ["BroydenController"]
