from .component import ZnnController

__all__ = ["ZnnController"]
