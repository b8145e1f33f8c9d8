from .component import Path

__all__ = ["Path"]
