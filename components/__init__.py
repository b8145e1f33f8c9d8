"""Components of the co-simulation: the contract, the models and the FMU adapter.

``REGISTRY`` maps each FMU model name to its component class (``"Path"`` ->
:class:`DesiredPath`: the Python class is named apart from :class:`pathlib.Path`). A
model's package is imported when its class is first looked up (``REGISTRY[name]``,
``components.CabinRobot``, ``from components import CabinRobot``), so a run loads only the
models it names; listing the names or testing one (``name in REGISTRY``) imports none.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping

# FMU model name -> (its package under components/, its component class)
MODELS = {
    "CabinRobot": ("cabin_robot", "CabinRobot"),
    "ZnnController": ("znn_controller", "ZnnController"),
    "Path": ("path", "DesiredPath"),
    "Disturbance": ("disturbance", "Disturbance"),
    "PneumaticCabinRobot": ("pneumatic_robot", "PneumaticCabinRobot"),
    "BroydenController": ("broyden_controller", "BroydenController"),
    "ModelBasedController": ("model_based_controller", "ModelBasedController"),
    "CausalZnnController": ("causal_znn_controller", "CausalZnnController"),
    "KalmanZnnController": ("kalman_znn_controller", "KalmanZnnController"),
    "MujocoCabinRobot": ("mujoco_robot", "MujocoCabinRobot"),
}
_PACKAGE_OF = {cls: package for package, cls in MODELS.values()}


def _load(class_name: str) -> type:
    cls = getattr(importlib.import_module(f"components.{_PACKAGE_OF[class_name]}"), class_name)
    globals()[class_name] = cls  # later lookups are plain attribute reads
    return cls


class Registry(Mapping):
    """FMU model name -> component class, each imported at its first lookup."""

    def __getitem__(self, name: str) -> type:
        if name not in MODELS:
            raise KeyError(name)
        return _load(MODELS[name][1])

    def __contains__(self, name: object) -> bool:
        return name in MODELS

    def __iter__(self) -> Iterator[str]:
        return iter(MODELS)

    def __len__(self) -> int:
        return len(MODELS)

    def __repr__(self) -> str:
        return f"Registry({', '.join(MODELS)})"


REGISTRY = Registry()


def __getattr__(name: str) -> type:
    if name in _PACKAGE_OF:
        return _load(name)
    raise AttributeError(f"module 'components' has no attribute {name!r}")


__all__ = ["REGISTRY", *_PACKAGE_OF]
