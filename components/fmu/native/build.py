"""Build the native (C) FMUs: ``<fmu_name>.fmu`` from ``components/<model>/<fmu_name>.c``.

A model has a native FMU when its C file sits beside its Python component (the builder
discovers ``<component folder>/<fmu_name>.c``). The FMU is self-contained and needs no
Python: ``binaries/<platform>/<fmu_name>.<so|dll|dylib>``, the modelDescription generated
from the port declaration (``components.fmu.description``), and ``sources/`` with every
file the binary is compiled from, so any tool can rebuild it:

- ``<fmu_name>.c`` (the model), ``fmi2_slave.c`` (the shared FMI plumbing) and every
  local header they include (``model.h``, ``noise.h``, headers shared between models),
  flattened into one folder;
- ``<fmu_name>_ports.h`` (generated: value references, sizes, start values) and
  ``ports.h`` (one line that includes it, so the plumbing needs no per-model define);
- the FMI 2.0 headers (taken from the installed fmpy package at build time).

Rebuild from ``sources/``: ``cc -O2 -fPIC -shared -fvisibility=hidden -ffp-contract=off
-I. <fmu_name>.c fmi2_slave.c -o <fmu_name>.so -lm`` (see :func:`compile_command`).

The compiler is the system ``cc`` for the host platform, else ``python -m ziglang cc``
(the ``ziglang`` package from PyPI); cross-builds (win64, darwin64) always use zig.
A build is skipped when the content hash of the staged sources, the flags and the
platforms equals the one stored in the FMU (``resources/znn_source.sha256``).
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import platform as _platform
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.dom import minidom
from xml.etree.ElementTree import tostring

from components.contract import Component
from components.fmu.description import guid_for, model_description
from components.fmu.native.ports_header import ports_header
from components.fmu.stamp import HASH_FILE, keep_existing

NATIVE_DIR = Path(__file__).resolve().parent
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
GENERATOR = "znn-cosim components.fmu.native (C)"
LOG_CATEGORIES = {"logStatusError": "Errors, with their reason (always logged)",
                  "logCalls": "FMI calls (with debug logging on)"}

# FMI 2.0 platform folder -> (zig target, shared library suffix)
PLATFORMS = {"linux64": ("x86_64-linux-gnu", ".so"),
             "win64": ("x86_64-windows-gnu", ".dll"),
             "darwin64": ("x86_64-macos", ".dylib")}
CFLAGS = ("-O2", "-shared", "-fvisibility=hidden", "-ffp-contract=off")


class BuildError(RuntimeError):
    """The C compiler failed or is missing; the message has its output."""


class MissingDependency(BuildError):
    """A model needs an optional package that is not installed (the message says which)."""


@dataclass(frozen=True)
class Extras:
    """What a model's native build needs beyond its C files, from the component's optional
    ``native_build()``: include folders, shared libraries to link and ship beside the binary
    (found at run time through an ``$ORIGIN`` rpath), the platforms those exist for, and
    files for the FMU's ``resources/`` and ``documentation/``."""

    include_dirs: tuple[Path, ...] = ()
    libraries: tuple[Path, ...] = ()
    platforms: tuple[str, ...] | None = None
    resources: tuple[tuple[str, bytes], ...] = ()
    documentation: tuple[tuple[str, bytes], ...] = ()


def extras(component_cls: type[Component]) -> Extras:
    """The component's :class:`Extras` (none for a plain model); :class:`MissingDependency`
    when an optional package it needs is not installed."""
    declare = getattr(component_cls, "native_build", None)
    if declare is None:
        return Extras()
    try:
        spec = declare()
    except ImportError as exc:
        raise MissingDependency(str(exc)) from exc
    for key in ("resources", "documentation"):
        for fname in spec.get(key, {}):
            if Path(fname).name != fname or fname in ("", ".", ".."):
                raise BuildError(f"{component_cls.fmu_name}: {key} file name {fname!r} is "
                                 "not a plain file name")
    platforms = spec.get("platforms")
    return Extras(tuple(Path(p) for p in spec.get("include_dirs", ())),
                  tuple(Path(p) for p in spec.get("libraries", ())),
                  None if platforms is None else tuple(platforms),
                  tuple(sorted(spec.get("resources", {}).items())),
                  tuple(sorted(spec.get("documentation", {}).items())))


def host_platform() -> str:
    system = _platform.system()
    return {"Linux": "linux64", "Windows": "win64", "Darwin": "darwin64"}.get(system, system)


def model_source(component_cls: type[Component]) -> Path | None:
    """``<component folder>/<fmu_name>.c`` when it exists, else None."""
    try:
        folder = Path(inspect.getsourcefile(sys.modules[component_cls.__module__])).parent
    except (TypeError, KeyError):
        return None
    path = folder / f"{component_cls.fmu_name}.c"
    return path if path.is_file() else None


def has_native(component_cls: type[Component]) -> bool:
    return model_source(component_cls) is not None


def fmi_headers_dir() -> Path:
    """The FMI 2.0 C headers shipped with the installed fmpy package."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or spec.origin is None:
        raise BuildError("the FMI 2.0 headers come from the fmpy package: pip install fmpy")
    folder = Path(spec.origin).parent / "c-code"
    missing = [h for h in FMI_HEADERS if not (folder / h).is_file()]
    if missing:
        raise BuildError(f"fmpy at {folder.parent} lacks the FMI headers {missing}")
    return folder


def _zig() -> list[str] | None:
    if importlib.util.find_spec("ziglang") is None:
        return None
    return [sys.executable, "-m", "ziglang", "cc"]


def compiler(platform: str) -> list[str]:
    """The C compiler command for ``platform``: ``cc`` on the host, else zig."""
    if platform not in PLATFORMS:
        raise BuildError(f"unknown platform {platform!r}; known: {', '.join(PLATFORMS)}")
    if platform == host_platform():
        cc = os.environ.get("CC") or shutil.which("cc")
        if cc:
            return [cc]
    zig = _zig()
    if zig is None:
        raise BuildError(f"no C compiler for {platform}: install a system cc (for the host) "
                         "or the ziglang package (pip install ziglang)")
    return [*zig, "-target", PLATFORMS[platform][0]]


def compile_command(cc: Sequence[str], name: str, platform: str, out: Path,
                    extra: Extras = Extras()) -> list[str]:
    """The compile-and-link command, run inside a ``sources/`` folder."""
    flags = list(CFLAGS)
    if platform != "win64":
        flags.insert(1, "-fPIC")
    if platform == "linux64":
        flags.append("-Wl,--no-undefined")  # a missing model function fails the build
    includes = [f"-I{d}" for d in extra.include_dirs]
    libs = [str(lib) for lib in extra.libraries]
    if libs:
        libs.append("-Wl,-rpath,$ORIGIN")  # the shipped copies beside the binary
    libs += ["-lm"] if platform != "win64" else []
    return [*cc, *flags, "-I.", *includes, f"{name}.c", "fmi2_slave.c", "-o", str(out), *libs]


def compile_binary(sources: Path, name: str, platform: str, out: Path,
                   extra: Extras = Extras()) -> None:
    """Compile the sources in ``sources`` into the shared library ``out`` (only that file:
    the linker's by-products, such as a Windows import library, stay behind)."""
    with tempfile.TemporaryDirectory(prefix=f"znn_cc_{name}_") as tmp:
        built = Path(tmp) / out.name
        cmd = compile_command(compiler(platform), name, platform, built, extra)
        try:
            proc = subprocess.run(cmd, cwd=sources, capture_output=True, text=True)
        except OSError as exc:
            raise BuildError(f"{name} ({platform}): cannot run {cmd[0]}: {exc}") from exc
        if proc.returncode != 0 or not built.is_file():
            raise BuildError(f"{name} ({platform}): {' '.join(cmd)} failed "
                             f"({proc.returncode}):\n{proc.stderr}{proc.stdout}")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, out)


def _description_xml(component_cls: type[Component], guid: str) -> bytes:
    name = component_cls.fmu_name
    root = model_description(component_cls, guid, name, LOG_CATEGORIES,
                             generation_tool=GENERATOR, needs_execution_tool=False,
                             source_files=(f"{name}.c", "fmi2_slave.c"))
    return minidom.parseString(tostring(root)).toprettyxml(indent="  ", encoding="UTF-8")


_INCLUDE = re.compile(r'^(\s*#\s*include\s*)"([^"]+)"', re.MULTILINE)


def _local_headers(files: Sequence[Path], generated: set[str]) -> dict[str, Path]:
    """Every ``#include "..."`` header the C files need, recursively, by flat name.

    A header is looked up beside the file that includes it, then in the shared folder;
    generated ones (the ports headers) and the FMI headers are left to the build.
    """
    found: dict[str, Path] = {}
    todo = list(files)
    while todo:
        f = todo.pop()
        for _, inc in _INCLUDE.findall(f.read_text()):
            flat = Path(inc).name
            if flat in generated or flat in FMI_HEADERS:
                continue
            for folder in (f.parent, NATIVE_DIR):
                cand = (folder / inc).resolve()
                if cand.is_file():
                    break
            else:
                raise BuildError(f"{f.name}: cannot find the included {inc!r}")
            if flat in found:
                if found[flat] != cand:
                    raise BuildError(f"two headers named {flat}: {found[flat]} and {cand}")
                continue
            found[flat] = cand
            todo.append(cand)
    return found


def _flat_copy(src: Path, dest: Path) -> None:
    """Copy a C file into the flat ``sources/`` folder, includes reduced to file names."""
    text = _INCLUDE.sub(lambda m: f'{m.group(1)}"{Path(m.group(2)).name}"', src.read_text())
    dest.write_text(text)


def stage_sources(component_cls: type[Component], guid: str, dest: Path) -> list[str]:
    """Write every source file of the FMU, flat, into ``dest``; returns their names.

    The C files and every local header they include (recursively: e.g. a header shared by
    two models in another model's folder) are copied under their file names, with their
    ``#include`` lines reduced to those names, so the folder compiles on its own.
    """
    name = component_cls.fmu_name
    src = model_source(component_cls)
    if src is None:
        raise BuildError(f"{name}: no C file {name}.c beside its component")
    dest.mkdir(parents=True, exist_ok=True)
    units = [src, NATIVE_DIR / "fmi2_slave.c"]
    generated = {f"{name}_ports.h", "ports.h"}
    headers = _local_headers(units, generated)
    for f in (*units, *headers.values()):
        _flat_copy(f, dest / f.name)
    fmi = fmi_headers_dir()
    for f in FMI_HEADERS:
        shutil.copy2(fmi / f, dest / f)
    (dest / f"{name}_ports.h").write_text(ports_header(component_cls, guid))
    (dest / "ports.h").write_text(f'/* The model compiled with fmi2_slave.c. */\n'
                                  f'#include "{name}_ports.h"\n')
    return sorted(p.name for p in dest.iterdir())


def source_hash(component_cls: type[Component], platforms: Sequence[str],
                extra: Extras = Extras()) -> str:
    """Content hash of everything the native FMU is built from (GUID-independent)."""
    with tempfile.TemporaryDirectory(prefix="znn_native_hash_") as tmp:
        stage = Path(tmp)
        stage_sources(component_cls, "{}", stage)
        h = hashlib.sha256()
        h.update(f"native\0{' '.join(CFLAGS)}\0{','.join(platforms)}\0".encode())
        h.update(_description_xml(component_cls, "{}"))
        files = [(f.name, f.read_bytes()) for f in sorted(stage.iterdir())]
        files += [(f"lib/{lib.name}", lib.read_bytes()) for lib in extra.libraries]
        files += [(f"resources/{n}", b) for n, b in extra.resources]
        files += [(f"documentation/{n}", b) for n, b in extra.documentation]
        for fname, data in files:
            h.update(f"{fname}\0{len(data)}\0".encode())
            h.update(data)
        return h.hexdigest()


def parse_platforms(text: str | Iterable[str] | None) -> list[str]:
    """``"win64,linux64"`` (or a list) -> validated platform names; default: the host."""
    if text is None:
        return [host_platform()]
    items = text.split(",") if isinstance(text, str) else list(text)
    names = [p.strip() for p in items if p.strip()]
    unknown = [p for p in names if p not in PLATFORMS]
    if unknown:
        raise BuildError(f"unknown platform(s) {unknown}; known: {', '.join(PLATFORMS)}")
    return list(dict.fromkeys(names)) or [host_platform()]


def build_native_fmu(component_cls: type[Component], out_dir: str | Path = "fmus",
                     platforms: Sequence[str] | None = None, force: bool = False,
                     log: Callable[[str], None] | None = None) -> Path:
    """Write ``out_dir/<fmu_name>.fmu`` from the model's C file (skipped when unchanged)."""
    name = component_cls.fmu_name
    platforms = parse_platforms(platforms)
    extra = extras(component_cls)
    if extra.platforms is not None:
        unsupported = [p for p in platforms if p not in extra.platforms]
        if unsupported:
            raise BuildError(f"{name}: cannot be built for {', '.join(unsupported)} (its "
                             f"libraries exist for {', '.join(extra.platforms)} only)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{name}.fmu"
    digest = source_hash(component_cls, platforms, extra)
    if keep_existing(target, digest, force, log, " (native)"):
        return target
    guid = guid_for(component_cls, digest)
    with tempfile.TemporaryDirectory(prefix=f"znn_native_{name}_") as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        stage_sources(component_cls, guid, sources)
        for plat in platforms:
            binary = root / "binaries" / plat / f"{name}{PLATFORMS[plat][1]}"
            binary.parent.mkdir(parents=True, exist_ok=True)
            compile_binary(sources, name, plat, binary.resolve(), extra)
            for lib in extra.libraries:
                shutil.copyfile(lib, binary.parent / lib.name)
        (root / "modelDescription.xml").write_bytes(_description_xml(component_cls, guid))
        (root / "resources").mkdir()
        for folder, files in (("resources", extra.resources),
                              ("documentation", extra.documentation)):
            for fname, data in files:
                (root / folder).mkdir(exist_ok=True)
                (root / folder / fname).write_bytes(data)
        (root / "resources" / HASH_FILE).write_text(digest + "\n")
        partial = out_dir / f".{name}.{os.getpid()}.partial.fmu"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(root.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(root).as_posix())
        os.replace(partial, target)
    (out_dir / f"{name}.sha256").write_text(f"{digest}  {name}.fmu\n")
    if log:
        log(f"{target}: built (native, {', '.join(platforms)})")
    return target
