"""Static description of a unit's model: variables and feedthrough, without instantiating it.

Read from an FMU's modelDescription.xml (any FMI 2.0 or 3.0 co-simulation FMU; FMI 3's
arrays and types through ``fmi3_info``) or from a component class of the contract. The
scenario checks and the evaluation plan use this, so a scenario is fully checked before any
FMU is loaded. The FMI facts the master relies on (supported version and kind, status
names) live here too, for ``fmu_unit`` to share.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from components.contract import Component
from orchestrator.cosim.fmi3_info import bounds3, dependencies3_from, refusal, variables3_from
from orchestrator.cosim.ports import split_index
from orchestrator.cosim.units import Variable, VariableQueries, flat_variables

FMI_STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")


def status_name(status: int) -> str | None:
    """``fmi2OK``..``fmi2Pending`` for an FMI 2 status code; None outside the standard."""
    return FMI_STATUS[status] if 0 <= status < len(FMI_STATUS) else None


class ModelInfoError(ValueError):
    pass


def _check_version(version: str | None, name: str) -> None:
    if version is not None and version != "2.0" and not version.startswith("3."):
        raise ModelInfoError(f"{name} is FMI {version}; this master runs FMI 2.0 and 3.0 "
                             "co-simulation FMUs")


def is_fmi3(md) -> bool:
    return md.fmiVersion.startswith("3.")


def check_supported(md, name: str) -> None:
    """Raise ModelInfoError unless fmpy ModelDescription ``md`` (of FMU ``name``) is an
    FMI 2.0 or 3.0 co-simulation model this master can drive (``fmi3_info.refusal``)."""
    _check_version(md.fmiVersion, name)
    if is_fmi3(md):
        why = refusal(md, name)
        if why:
            raise ModelInfoError(why)
    elif md.coSimulation is None:
        raise ModelInfoError(f"{name} is not a co-simulation FMU (model exchange only)")


def binary_path(md) -> str:
    """The FMU's shared library of this platform, relative to the FMU root: FMI 2 names
    the platform folder ``linux64``, FMI 3 ``x86_64-linux``."""
    import fmpy

    plat = fmpy.platform_tuple if is_fmi3(md) else fmpy.platform
    return f"binaries/{plat}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"


def check_runnable(has: Callable[[str], bool], md, name: str) -> None:
    """Raise ModelInfoError unless the FMU (``has(relative path)`` tells whether a file is
    in it) carries the shared library of this platform, and the resources its kind needs:
    a PythonFMU binary loads its slave script from ``resources/`` and crashes the process
    when it is gone."""
    binary = binary_path(md)
    if not has(binary):
        raise ModelInfoError(f"{name} has no binary for this platform ({binary} is missing); "
                             "it cannot run here")
    if "pythonfmu" in (md.generationTool or "").lower():
        if not has("resources/slavemodule.txt"):
            raise ModelInfoError(f"{name} is a PythonFMU without its resources "
                                 "(resources/slavemodule.txt is missing); it cannot run")


def _zip_has(path: Path) -> Callable[[str], bool]:
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    return names.__contains__


def dir_has(folder: Path) -> Callable[[str], bool]:
    """``has`` for an unzipped FMU folder."""
    return lambda rel: (folder / rel).is_file()


@dataclass
class ModelInfo(VariableQueries):
    """What the checks need to know about a model. ``source``: FMU path or component name."""

    model_name: str
    variables: dict[str, Variable]
    dependencies: dict[str, tuple[str, ...]]
    source: str
    fmi_version: str = "2.0"
    description: str = ""
    can_get_state: bool = True
    ranges: dict[str, tuple[float | None, float | None]] = field(default_factory=dict)
    generation_tool: str = ""  # the modelDescription's; "" for a component class

    def ports(self, causality: str | None = None) -> dict[str, list[str]]:
        """Port name -> flat names (``Pa`` -> ``Pa[1]``..), optionally of one causality."""
        result: dict[str, list[str]] = {}
        for v in self.variables.values():
            if causality is None or v.causality == causality:
                result.setdefault(v.port or v.name, []).append(v.name)
        for names in result.values():
            names.sort(key=lambda n: self.variables[n].index)
        return result


def from_component(cls: type[Component]) -> ModelInfo:
    return ModelInfo(cls.fmu_name, flat_variables(cls), cls.feedthrough(),
                     source=f"component:{cls.fmu_name}", description=cls.fmu_description)


def start_value(sv) -> Any:
    """A modelDescription start attribute in its Python type (None when absent)."""
    if sv.start is None:
        return None
    if sv.type == "Real":
        return float(sv.start)
    if sv.type in ("Integer", "Enumeration"):
        return int(sv.start)
    if sv.type == "Boolean":
        return sv.start in (True, 1, "true", "1")
    return sv.start


def variables_from(md) -> dict[str, Variable]:
    """Flat variables of an fmpy ModelDescription; ``x[i]`` names give port ``x``; an
    FMI 3 array gives its elements (``fmi3_info.variables3_from``)."""
    if is_fmi3(md):
        return variables3_from(md)
    variables: dict[str, Variable] = {}
    for sv in md.modelVariables:
        port, index = split_index(sv.name)
        phys = sv.unit or (sv.declaredType.unit if sv.declaredType is not None else None) or ""
        # fmpy fills an absent variability with "continuous", which only a Real can be;
        # "" leaves Variable's default (discrete)
        variability = "" if sv.type != "Real" and sv.variability == "continuous" \
            else sv.variability
        declared = sv.declaredType if sv.type == "Enumeration" else None
        items = tuple((i.name, int(i.value)) for i in getattr(declared, "items", None) or ())
        variables[sv.name] = Variable(sv.name, sv.valueReference, sv.causality, sv.type, phys,
                                      start_value(sv), sv.description or "", port, index,
                                      variability or "",
                                      declared.name if declared is not None else "", items)
    return variables


def dependencies_from(md) -> dict[str, tuple[str, ...]]:
    """Direct feedthrough per output from ModelStructure; an output without dependency
    information depends on every input (FMI 2.0, section 2.2.8)."""
    if is_fmi3(md):
        return dependencies3_from(md, variables_from(md))
    inputs = tuple(sv.name for sv in md.modelVariables if sv.causality == "input")
    listed = {u.variable.name: u for u in md.outputs}
    deps: dict[str, tuple[str, ...]] = {}
    for sv in md.modelVariables:
        if sv.causality != "output":
            continue
        u = listed.get(sv.name)
        if u is None or u.dependencies is None:
            deps[sv.name] = inputs
        else:
            deps[sv.name] = tuple(d.name for d in u.dependencies if d.causality == "input")
    return deps


def fmi_version_of(path: Path) -> str | None:
    """The fmiVersion of an FMU file or unzipped folder."""
    if path.is_dir():
        import xml.etree.ElementTree as ET

        for _, elem in ET.iterparse(path / "modelDescription.xml", events=("start",)):
            return elem.get("fmiVersion")
    return _fmi_version(path)


def _fmi_version(path: Path) -> str | None:
    """The fmiVersion attribute, read before fmpy parses (it cannot parse every version)."""
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(path) as z, z.open("modelDescription.xml") as f:
            for _, elem in ET.iterparse(f, events=("start",)):
                return elem.get("fmiVersion")
    except (KeyError, ET.ParseError, OSError) as exc:
        raise ModelInfoError(f"cannot read modelDescription.xml of {path}: {exc}") from exc
    return None


_READ: dict[tuple, tuple[ModelInfo, Any]] = {}  # per process, by file identity: (info, md)


def _identity(path: Path, sizes: tuple = ()) -> tuple:
    st = path.stat()  # of a regular file, else refused by _from_fmu
    return (str(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, sizes)


def description_read(path: Path):
    """fmpy's model description of the FMU file ``path`` if :func:`from_fmu` has read
    this very file in this process (its unit then need not parse it again), else None."""
    try:
        found = _READ.get(_identity(Path(path)))
    except OSError:
        return None
    return None if found is None else found[1]


def from_fmu(path: str | Path, structural: Mapping[int, int] | None = None) -> ModelInfo:
    """Read an FMU's modelDescription; raises ModelInfoError for non-FMUs, model exchange
    only FMUs, FMI versions other than 2.0 and 3.0, and FMI 3 features it does not run.
    ``structural``: value reference -> value of FMI 3 structural parameters, for the array
    sizes they give (their start values otherwise). An unchanged file is read once per
    process."""
    path = Path(path)
    if not path.exists():
        raise ModelInfoError(f"FMU not found: {path}")
    sizes = tuple(sorted((int(k), int(v)) for k, v in (structural or {}).items()))
    key = _identity(path, sizes)
    if key not in _READ:
        _READ[key] = _from_fmu(path, dict(sizes))
    info = _READ[key][0]  # a copy of its tables: a caller may edit them
    return replace(info, variables=dict(info.variables), dependencies=dict(info.dependencies),
                   ranges=dict(info.ranges))


def _from_fmu(path: Path, structural: Mapping[int, int]) -> tuple[ModelInfo, Any]:
    import fmpy

    from orchestrator.cosim.archive import check_binary, open_archive, read_xml

    with open_archive(path) as z:  # a regular file; members and sizes checked
        if "modelDescription.xml" not in z.NameToInfo:
            raise ModelInfoError(f"cannot read modelDescription.xml of {path}: "
                                 "there is no modelDescription.xml in the archive")
        read_xml(z, "modelDescription.xml", path)
    _check_version(_fmi_version(path), path.name)
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises various types for broken archives
        raise ModelInfoError(f"cannot read modelDescription.xml of {path}: {exc}") from exc
    check_supported(md, path.name)
    check_runnable(_zip_has(path), md, path.name)
    check_binary(path, md)
    _check_unique(md, path)
    if is_fmi3(md):
        variables = variables3_from(md, structural)
        deps = dependencies3_from(md, variables)
    else:
        variables, deps = variables_from(md), dependencies_from(md)
    ranges = {}
    by_vr: dict[int, list[str]] = {}
    for v in variables.values():  # an FMI 3 array's bounds hold for each element
        by_vr.setdefault(v.vr, []).append(v.name)
    if is_fmi3(md):
        with zipfile.ZipFile(path) as z:
            for vr, bounds in bounds3(z.read("modelDescription.xml")).items():
                ranges.update(dict.fromkeys(by_vr.get(vr, []), bounds))
    for sv in md.modelVariables if not is_fmi3(md) else ():
        lo = getattr(sv, "min", None)
        hi = getattr(sv, "max", None)
        if lo is not None or hi is not None:
            ranges[sv.name] = (None if lo is None else float(lo),
                               None if hi is None else float(hi))
    return ModelInfo(md.modelName, variables, deps, source=str(path), fmi_version=md.fmiVersion,
                     description=md.description or "",
                     can_get_state=bool(md.coSimulation.canGetAndSetFMUstate), ranges=ranges,
                     generation_tool=md.generationTool or ""), md


def _check_unique(md, path: Path) -> None:
    """Refuse two variables of one name (FMI 2.0 §2.2.7: names are unique)."""
    seen: dict[str, int] = {}
    for sv in md.modelVariables:
        if sv.name in seen:
            raise ModelInfoError(f"{path}: variable {sv.name!r} is declared twice (value "
                                 f"references {seen[sv.name]} and {sv.valueReference}); "
                                 "variable names must be unique")
        seen[sv.name] = sv.valueReference
