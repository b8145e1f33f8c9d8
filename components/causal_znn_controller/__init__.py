from .component import CausalZnnController

__all__ = ["CausalZnnController"]
