from .component import DesiredPath

__all__ = ["DesiredPath"]
