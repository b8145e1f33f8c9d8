"""Where MuJoCo's C library and headers are: the ``mujoco-core`` wheel (optional extra).

The native FMU links the wheel's ``libmujoco.so`` and ships a copy of it beside its own
binary (found at run time through an ``$ORIGIN`` rpath), with MuJoCo's license text.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

INSTALL_HINT = "pip install 'znn-cosim[mujoco]' (the mujoco-core wheel: libmujoco and headers)"


class MujocoMissing(ImportError):
    """The optional ``mujoco`` package (or its C library) is not installed."""


def package_dir() -> Path:
    spec = importlib.util.find_spec("mujoco")
    if spec is None or spec.origin is None:
        raise MujocoMissing(f"MujocoCabinRobot needs MuJoCo: {INSTALL_HINT}")
    return Path(spec.origin).parent


def include_dir() -> Path:
    folder = package_dir() / "include"
    if not (folder / "mujoco" / "mujoco.h").is_file():
        raise MujocoMissing(f"the installed mujoco package has no C headers in {folder}: "
                            f"{INSTALL_HINT}")
    return folder


def shared_library() -> Path:
    """``libmujoco.so.<version>`` of the installed wheel (Linux)."""
    found = sorted(package_dir().glob("libmujoco.so.*"))
    if not found:
        raise MujocoMissing(f"the installed mujoco package has no libmujoco.so: {INSTALL_HINT}")
    return found[-1]


def license_texts() -> dict[str, bytes]:
    """MuJoCo's license files from the wheel's metadata, by file name."""
    from importlib.metadata import PackageNotFoundError, distribution

    texts: dict[str, bytes] = {}
    for dist_name in ("mujoco-core", "mujoco"):
        try:
            dist = distribution(dist_name)
        except PackageNotFoundError:
            continue
        for f in dist.files or ():
            if "licenses" in f.parts or f.name.upper().startswith("LICENSE"):
                path = Path(dist.locate_file(f))
                if path.is_file():
                    texts.setdefault(f"MuJoCo_{f.name}", path.read_bytes())
        if texts:
            break
    if not texts:
        raise MujocoMissing(f"no MuJoCo license text found in the installed wheel: {INSTALL_HINT}")
    return texts
