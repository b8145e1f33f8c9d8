"""Build the native (C) FMUs: ``<fmu_name>.fmu`` from ``components/<model>/<fmu_name>.c``,
as FMI 2.0 and as FMI 3.0 from the same model file and port declaration.

A model has a native FMU when its C file sits beside its Python component (the builder
discovers ``<component folder>/<fmu_name>.c``). The FMU is self-contained and needs no
Python: ``binaries/<platform>/<fmu_name>.<so|dll|dylib>``, the modelDescription generated
from the port declaration (``components.fmu.description``), and ``sources/`` with every
file the binary is compiled from, so any tool can rebuild it:

- ``<fmu_name>.c`` (the model), ``fmi2_slave.c`` or ``fmi3_slave.c`` (the shared FMI
  plumbing of that version) and every local header they include (``slave_core.h``, what
  both versions share; ``model.h``, ``noise.h``, headers shared between models),
  flattened into one folder;
- ``<fmu_name>_ports.h`` (generated: value references, sizes, start values) and
  ``ports.h`` (one line that includes it, so the plumbing needs no per-model define);
- the FMI headers of the version (taken from the installed fmpy package at build time);
- FMI 3.0 only: ``buildDescription.xml`` (FMI 2.0 lists the files in the
  modelDescription's ``<SourceFiles>``).

Rebuild from ``sources/``: ``cc -O2 -fPIC -shared -fvisibility=hidden -ffp-contract=off
-I. <fmu_name>.c fmi2_slave.c -o <fmu_name>.so -lm`` (``fmi3_slave.c`` for FMI 3.0; see
:func:`compile_command`). The two versions differ in the binary folder names
(``linux64`` / ``x86_64-linux``), the modelDescription (:mod:`components.fmu.description`,
:mod:`components.fmu.description3`) and the plumbing file; the GUID / instantiationToken
is made the same way from each build's own source hash.

The compiler is the system ``cc`` (or ``$CC``) for the host platform, else ``python -m
ziglang cc`` (the ``ziglang`` package, a dependency, so a machine without a C compiler
builds them too); cross-builds (win64, darwin64) always use zig.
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
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from xml.etree.ElementTree import Element, tostring

from components.contract import Component
from components.fmu.description import guid_for, model_description
from components.fmu.description3 import build_description3, model_description3
from components.fmu.native.ports_header import ports_header
from components.fmu.stamp import HASH_FILE, keep_existing

NATIVE_DIR = Path(__file__).resolve().parent
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
VERSIONS = (2, 3)  # the FMI versions every native model is built as
HEADERS = {2: FMI_HEADERS, 3: FMI3_HEADERS}
SLAVE = {2: "fmi2_slave.c", 3: "fmi3_slave.c"}  # the plumbing of each version
GENERATOR = "znn-cosim components.fmu.native (C)"
LOG_CATEGORIES = {"logStatusError": "Errors, with their reason (always logged)",
                  "logCalls": "FMI calls (with debug logging on)"}

# FMI 2.0 platform folder -> (zig target, shared library suffix)
PLATFORMS = {"linux64": ("x86_64-linux-gnu", ".so"),
             "win64": ("x86_64-windows-gnu", ".dll"),
             "darwin64": ("x86_64-macos", ".dylib")}
# FMI 3.0 platform tuple per FMI 2.0 platform folder (our platform names are FMI 2.0's)
FMI3_PLATFORMS = {"linux64": "x86_64-linux", "win64": "x86_64-windows",
                  "darwin64": "x86_64-darwin"}
CFLAGS = ("-O2", "-shared", "-fvisibility=hidden", "-ffp-contract=off")


def binary_folder(platform: str, version: int = 2) -> str:
    """The ``binaries/`` subfolder of ``platform`` in an FMI ``version`` FMU."""
    return platform if version == 2 else FMI3_PLATFORMS[platform]


def _check_version(version: int) -> None:
    if version not in VERSIONS:
        raise BuildError(f"FMI version {version!r}: the native build makes "
                         f"{' and '.join(map(str, VERSIONS))}")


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
    """The FMI 2.0 and 3.0 C headers shipped with the installed fmpy package."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or spec.origin is None:
        raise BuildError("the FMI headers come from the fmpy package: pip install fmpy")
    folder = Path(spec.origin).parent / "c-code"
    missing = [h for h in (*FMI_HEADERS, *FMI3_HEADERS) if not (folder / h).is_file()]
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
                         "or the ziglang package (pip install ziglang, a dependency of "
                         "znn-cosim)")
    return [*zig, "-target", PLATFORMS[platform][0]]


def compiler_label(platform: str) -> str:
    """How ``platform`` is compiled here, for the build line: ``cc`` (or $CC) or ``zig cc``."""
    cmd, zig = compiler(platform), _zig()
    return "zig cc" if zig is not None and cmd[:len(zig)] == zig else Path(cmd[0]).name


def compile_command(cc: Sequence[str], name: str, platform: str, out: Path,
                    extra: Extras = Extras(), version: int = 2) -> list[str]:
    """The compile-and-link command of the FMI ``version`` binary, run inside a
    ``sources/`` folder."""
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
    return [*cc, *flags, "-I.", *includes, f"{name}.c", SLAVE[version], "-o", str(out),
            *libs]


def compile_binary(sources: Path, name: str, platform: str, out: Path,
                   extra: Extras = Extras(), version: int = 2) -> None:
    """Compile the sources in ``sources`` into the shared library ``out`` (only that file:
    the linker's by-products, such as a Windows import library, stay behind)."""
    with tempfile.TemporaryDirectory(prefix=f"znn_cc_{name}_") as tmp:
        built = Path(tmp) / out.name
        cmd = compile_command(compiler(platform), name, platform, built, extra, version)
        try:
            proc = subprocess.run(cmd, cwd=sources, capture_output=True, text=True)
        except OSError as exc:
            raise BuildError(f"{name} ({platform}): cannot run {cmd[0]}: {exc}") from exc
        if proc.returncode != 0 or not built.is_file():
            raise BuildError(f"{name} ({platform}): {' '.join(cmd)} failed "
                             f"({proc.returncode}):\n{proc.stderr}{proc.stdout}")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, out)


def _description_root(component_cls: type[Component], guid: str, version: int = 2) -> Element:
    name = component_cls.fmu_name
    if version == 3:
        return model_description3(component_cls, guid, name, LOG_CATEGORIES,
                                  generation_tool=GENERATOR)
    return model_description(component_cls, guid, name, LOG_CATEGORIES,
                             generation_tool=GENERATOR, needs_execution_tool=False,
                             source_files=(f"{name}.c", SLAVE[2]))


def _pretty(root: Element) -> bytes:
    from xml.dom import minidom  # only a build pretty-prints a description

    return minidom.parseString(tostring(root)).toprettyxml(indent="  ", encoding="UTF-8")


def _description_xml(component_cls: type[Component], guid: str, version: int = 2) -> bytes:
    return _pretty(_description_root(component_cls, guid, version))


_INCLUDE = re.compile(r'^(\s*#\s*include\s*)"([^"]+)"', re.MULTILINE)


_INCLUDES: dict[tuple, list[str]] = {}  # (path, size, mtime) -> its "..." includes


def _includes(f: Path) -> list[str]:
    """The ``#include "..."`` names of C file ``f``, read once a process while it is
    unchanged (the FMI slave and the shared headers serve every model)."""
    st = f.stat()
    key = (str(f), st.st_size, st.st_mtime_ns)
    if key not in _INCLUDES:
        _INCLUDES[key] = [inc for _, inc in _INCLUDE.findall(f.read_text())]
    return _INCLUDES[key]


def _local_headers(files: Sequence[Path], generated: set[str]) -> dict[str, Path]:
    """Every ``#include "..."`` header the C files need, recursively, by flat name.

    A header is looked up beside the file that includes it, then in the shared folder;
    generated ones (the ports headers) and the FMI headers are left to the build.
    """
    found: dict[str, Path] = {}
    todo = list(files)
    while todo:
        f = todo.pop()
        for inc in _includes(f):
            flat = Path(inc).name
            if flat in generated or flat in FMI_HEADERS or flat in FMI3_HEADERS:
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


def _units(src: Path, version: int) -> list[Path]:
    """The C files compiled into the binary: the model and the plumbing of ``version``."""
    return [src, NATIVE_DIR / SLAVE[version]]


def stage_sources(component_cls: type[Component], guid: str, dest: Path,
                  version: int = 2) -> list[str]:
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
    units = _units(src, version)
    generated = {f"{name}_ports.h", "ports.h"}
    headers = _local_headers(units, generated)
    for f in (*units, *headers.values()):
        _flat_copy(f, dest / f.name)
    fmi = fmi_headers_dir()
    for f in HEADERS[version]:
        shutil.copy2(fmi / f, dest / f)
    (dest / f"{name}_ports.h").write_text(ports_header(component_cls, guid))
    (dest / "ports.h").write_text(f'/* The model compiled with {SLAVE[version]}. */\n'
                                  f'#include "{name}_ports.h"\n')
    if version == 3:
        (dest / "buildDescription.xml").write_bytes(
            _pretty(build_description3(name, [u.name for u in units])))
    return sorted(p.name for p in dest.iterdir())


_HASHES: dict[tuple, str] = {}  # source_hash per process, while its inputs are unchanged


def _extras_key(extra: Extras) -> str:
    """What the extras add to the inputs: include folders, each library's path, size and
    mtime, and the digest of the resources and documentation."""
    h = hashlib.sha256()
    for d in extra.include_dirs:
        h.update(f"inc\0{d}\0".encode())
    for lib in extra.libraries:
        st = lib.stat()
        h.update(f"lib\0{lib}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
    for kind, files in (("res", extra.resources), ("doc", extra.documentation)):
        for fname, data in files:
            h.update(f"{kind}\0{fname}\0{len(data)}\0".encode())
            h.update(data)
    return h.hexdigest()


def _inputs_key(component_cls: type[Component], platforms: Sequence[str],
                extra: Extras = Extras(), version: int = 2) -> tuple | None:
    """What :func:`source_hash` reads, cheaply: each source file's path, size and mtime,
    and the unformatted modelDescription (the formatting is the costly part)."""
    src = model_source(component_cls)
    if src is None:
        return None
    name = component_cls.fmu_name
    try:
        units = _units(src, version)
        files = [*units, *_local_headers(units, {f"{name}_ports.h", "ports.h"}).values(),
                 *(fmi_headers_dir() / h for h in HEADERS[version])]
        stats = tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files)
    except (BuildError, OSError):
        return None
    root = _description_root(component_cls, "{}", version)
    return (component_cls.__module__, component_cls.__qualname__, version, tuple(platforms),
            stats,
            hashlib.sha256(tostring(root)).hexdigest(), ports_header(component_cls, "{}"),
            _extras_key(extra))


_BATCH: list[dict] = []  # per batch: the package listing ("files") and its "stamp"


@contextmanager
def one_batch():
    """Within: the components package is listed and stamped once for every model checked,
    not once per model (the listing is a moment's: a later batch lists it again)."""
    _BATCH.append({})
    try:
        yield
    finally:
        _BATCH.pop()


def _package_files() -> list[Path]:
    """Every .py, .c and .h file of the components package, sorted."""
    if _BATCH and "files" in _BATCH[-1]:
        return _BATCH[-1]["files"]
    root = NATIVE_DIR.parents[1]  # components/
    files = sorted(p for p in root.rglob("*") if p.suffix in (".py", ".c", ".h"))
    if _BATCH:
        _BATCH[-1]["files"] = files
    return files


def _package_stamp() -> str:
    """The path, size and mtime of every file of the components package, hashed."""
    if _BATCH and "stamp" in _BATCH[-1]:
        return _BATCH[-1]["stamp"]
    h = hashlib.sha256()
    for f in _package_files():
        st = f.stat()
        h.update(f"{f}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
    if _BATCH:
        _BATCH[-1]["stamp"] = h.hexdigest()
    return h.hexdigest()


def _tree_key(component_cls: type[Component], platforms: Sequence[str],
              extra: Extras = Extras(), version: int = 2) -> str | None:
    """A key that changes whenever anything the source hash depends on may have: the
    path, size and mtime of every file of the components package (the models, their C
    twins, the description generator), of the model's C files and headers and of the FMI
    headers, the versions of Python, numpy and fmpy, the flags and platforms."""
    import numpy
    from fmpy import __version__ as fmpy_version

    src = model_source(component_cls)
    if src is None:
        return None
    try:
        units = _units(src, version)  # the model's C file may lie elsewhere
        files = [*units, *_local_headers(units, {f"{component_cls.fmu_name}_ports.h",
                                                 "ports.h"}).values()]
        files += [fmi_headers_dir() / h for h in HEADERS[version]]
        h = hashlib.sha256(f"{component_cls.__module__}.{component_cls.__qualname__}\0"
                           f"fmi{version}\0"
                           f"{sys.version}\0{numpy.__version__}\0{fmpy_version}\0"
                           f"{' '.join(CFLAGS)}\0{','.join(platforms)}\0"
                           f"{_extras_key(extra)}\0{_package_stamp()}\0".encode())
        for f in files:
            st = f.stat()
            h.update(f"{f}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
        return h.hexdigest()
    except (BuildError, OSError):
        return None


def _memo_file() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "znn-cosim" / "native-source-hashes.json"


def _remembered(key: str) -> str | None:
    import json

    try:
        return json.loads(_memo_file().read_text()).get(key)
    except (OSError, ValueError, AttributeError):
        return None


def _remember(key: str, digest: str, keep: int = 64) -> None:
    """Write the memo beside itself and rename it into place (parallel runs)."""
    import json

    path = _memo_file()
    try:
        memo = json.loads(path.read_text())
        memo = memo if isinstance(memo, dict) else {}
    except (OSError, ValueError):
        memo = {}
    memo[key] = digest
    memo = dict(list(memo.items())[-keep:])
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_text(json.dumps(memo))
        os.replace(tmp, path)
    except OSError:
        pass


def source_hash(component_cls: type[Component], platforms: Sequence[str],
                extra: Extras = Extras(), version: int = 2) -> str:
    """Content hash of everything the native FMU is built from (GUID-independent).
    Computed once per process while its inputs are unchanged, and remembered in the user
    cache under :func:`_tree_key` across processes."""
    tree = _tree_key(component_cls, platforms, extra, version)
    if tree is not None and (digest := _remembered(tree)) is not None:
        return digest
    key = _inputs_key(component_cls, platforms, extra, version)
    if key is not None and key in _HASHES:
        digest = _HASHES[key]
    else:
        digest = _source_hash(component_cls, platforms, extra, version)
        if key is not None:
            _HASHES[key] = digest
    if tree is not None:
        _remember(tree, digest)
    return digest


def _source_hash(component_cls: type[Component], platforms: Sequence[str],
                 extra: Extras = Extras(), version: int = 2) -> str:
    with tempfile.TemporaryDirectory(prefix="znn_native_hash_") as tmp:
        stage = Path(tmp)
        stage_sources(component_cls, "{}", stage, version)
        h = hashlib.sha256()
        # FMI 2 keeps its earlier hash input, so its GUIDs follow the sources alone
        tag = "" if version == 2 else f"fmi{version}\0"
        h.update(f"native\0{tag}{' '.join(CFLAGS)}\0{','.join(platforms)}\0".encode())
        h.update(_description_xml(component_cls, "{}", version))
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
                     log: Callable[[str], None] | None = None, version: int = 2) -> Path:
    """Write ``out_dir/<fmu_name>.fmu``, FMI ``version`` (2 or 3), from the model's C file
    (skipped when unchanged)."""
    _check_version(version)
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
    digest = source_hash(component_cls, platforms, extra, version)
    flavour = " (native)" if version == 2 else f" (native, FMI {version}.0)"
    if keep_existing(target, digest, force, log, flavour):
        return target
    guid = guid_for(component_cls, digest)
    with tempfile.TemporaryDirectory(prefix=f"znn_native_{name}_") as tmp:
        root = Path(tmp) / "fmu"
        sources = root / "sources"
        stage_sources(component_cls, guid, sources, version)
        for plat in platforms:
            binary = (root / "binaries" / binary_folder(plat, version) /
                      f"{name}{PLATFORMS[plat][1]}")
            binary.parent.mkdir(parents=True, exist_ok=True)
            compile_binary(sources, name, plat, binary.resolve(), extra, version)
            for lib in extra.libraries:
                shutil.copyfile(lib, binary.parent / lib.name)
        (root / "modelDescription.xml").write_bytes(
            _description_xml(component_cls, guid, version))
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
        built = ", ".join(f"{p} by {compiler_label(p)}" for p in platforms)
        log(f"{target}: built (native{'' if version == 2 else ', FMI 3.0'}, {built})")
    return target
