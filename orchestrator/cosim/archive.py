"""Archives from someone else (FMUs, SSPs), checked before anything is read or written.

An archive is a regular file (not a device, FIFO or folder: those are refused before they
are opened). Its members stay inside it: no absolute name, no ``..`` part, no backslash or
NUL, no symbolic link or other special file. Its size is bounded: at most ``MAX_ENTRIES``
members, ``MAX_UNPACKED`` bytes unpacked (the declared sizes are checked first, and the
bytes are counted again while extracting, so a member that lies about its size stops at
the limit), and an XML description at most ``MAX_XML`` bytes. Each limit is raised with an
environment variable (the error names it)::

    ZNN_COSIM_MAX_UNPACKED_MB   (default 1024 MiB)
    ZNN_COSIM_MAX_ENTRIES       (default 10 000)
    ZNN_COSIM_MAX_XML_MB        (default 16 MiB)
"""

from __future__ import annotations

import os
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from orchestrator.cosim.model_info import ModelInfoError

_MIB = 1 << 20
_LIMITS = {  # env variable -> (default, unit in bytes, what it bounds)
    "ZNN_COSIM_MAX_UNPACKED_MB": (1024, _MIB, "unpacked bytes"),
    "ZNN_COSIM_MAX_ENTRIES": (10_000, 1, "members"),
    "ZNN_COSIM_MAX_XML_MB": (16, _MIB, "bytes of XML"),
}


class ArchiveError(ModelInfoError):
    """An archive that is refused; the message names it (and the member)."""


def limit(env: str) -> int:
    """The limit ``env`` sets (bytes or a count); a malformed value is refused."""
    default, unit, _ = _LIMITS[env]
    text = os.environ.get(env)
    if text is None:
        return default * unit
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0:
        raise ArchiveError(f"{env}={text!r}: must be a positive number")
    return int(value * unit)


def _too_big(path, what: str, env: str, size: int) -> ArchiveError:
    return ArchiveError(f"{path}: {what} is {size:,} {_LIMITS[env][2]}, above the limit of "
                        f"{limit(env):,} (raise it with {env})")


def regular_file(path: str | Path, kind: str = "archive") -> Path:
    """``path`` if it is an existing regular file (after symbolic links); else refused at
    once, without opening it (a FIFO would block, ``/dev/zero`` never ends)."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ArchiveError(f"{kind} not found or unreadable: {path} ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        what = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise ArchiveError(f"{kind} {path} is {what}: expected a .{kind.lower()} archive "
                           "file")
    return path


def member_problem(info: zipfile.ZipInfo) -> str | None:
    """Why a member may not be unpacked, or None."""
    name = info.filename
    if not name or "\\" in name or "\0" in name:
        return "has a backslash, a NUL or no name"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "is an absolute path"
    if ".." in PurePosixPath(name).parts:
        return "has a '..' part (it would leave the archive)"
    mode = info.external_attr >> 16
    if info.create_system == 3 and mode and stat.S_IFMT(mode) not in (0, stat.S_IFREG,
                                                                       stat.S_IFDIR):
        kind = "a symbolic link" if stat.S_ISLNK(mode) else "a special file"
        return f"is {kind}"
    return None


def check(archive: zipfile.ZipFile, path) -> list[zipfile.ZipInfo]:
    """The members of ``archive`` (the file ``path``), refused as a whole when one of them
    may not be unpacked or they are too many or too big (by their declared sizes)."""
    members = archive.infolist()
    if len(members) > limit("ZNN_COSIM_MAX_ENTRIES"):
        raise _too_big(path, "the archive", "ZNN_COSIM_MAX_ENTRIES", len(members))
    seen: set[str] = set()
    for info in members:
        key = info.filename.rstrip("/")
        bad = member_problem(info) or ("appears twice" if key in seen else None)
        seen.add(key)
        if bad:
            raise ArchiveError(f"{path}: member {info.filename!r} {bad}; refused")
    total = sum(i.file_size for i in members)
    if total > limit("ZNN_COSIM_MAX_UNPACKED_MB"):
        raise _too_big(path, "the unpacked archive", "ZNN_COSIM_MAX_UNPACKED_MB", total)
    return members


def open_archive(path: str | Path, kind: str = "FMU") -> zipfile.ZipFile:
    """``path`` opened as a zip archive whose members passed :func:`check`."""
    path = regular_file(path, kind)
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ArchiveError(f"{path}: not an {kind} (not a zip archive): {exc}") from None
    try:
        check(archive, path)
    except BaseException:
        archive.close()
        raise
    return archive


def read_xml(archive: zipfile.ZipFile, member: str, path) -> bytes:
    """Member ``member`` (an XML description) read whole, at most ``MAX_XML`` bytes."""
    cap = limit("ZNN_COSIM_MAX_XML_MB")
    info = archive.getinfo(member)
    if info.file_size > cap:
        raise _too_big(path, member, "ZNN_COSIM_MAX_XML_MB", info.file_size)
    with archive.open(info) as f:
        data = f.read(cap + 1)
    if len(data) > cap:
        raise _too_big(path, member, "ZNN_COSIM_MAX_XML_MB", len(data))
    return data


def check_xml_file(file: Path, path) -> None:
    """Refuse an unpacked XML file above ``MAX_XML`` bytes (``path``: the archive)."""
    size = file.stat().st_size
    if size > limit("ZNN_COSIM_MAX_XML_MB"):
        raise _too_big(path, file.name, "ZNN_COSIM_MAX_XML_MB", size)


def extract(archive: zipfile.ZipFile, dest: Path, path) -> None:
    """Every member of ``archive`` (the file ``path``) into the existing folder ``dest``,
    counting the bytes written: a member that yields more than it declares, or a total
    above the limit, stops the extraction (the caller removes ``dest``)."""
    cap = limit("ZNN_COSIM_MAX_UNPACKED_MB")
    written = 0
    for info in check(archive, path):
        try:
            written = _extract_one(archive, info, dest, path, written, cap)
        except (zipfile.BadZipFile, zlib.error, EOFError, FileExistsError,
                NotADirectoryError, IsADirectoryError) as exc:  # the archive's fault
            raise ArchiveError(f"{path}: member {info.filename!r} cannot be unpacked: "
                               f"{exc}") from None


def _extract_one(archive, info, dest: Path, path, written: int, cap: int) -> int:
    """Write one member; the bytes written so far, after it."""
    target = dest.joinpath(*PurePosixPath(info.filename).parts)
    if info.is_dir():
        target.mkdir(parents=True, exist_ok=True)
        return written
    target.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    with archive.open(info) as src, os.fdopen(fd, "wb") as out:
        size = 0
        while chunk := src.read(1 << 20):
            size += len(chunk)
            written += len(chunk)
            if size > info.file_size or written > cap:
                raise _too_big(path, f"member {info.filename!r}",
                               "ZNN_COSIM_MAX_UNPACKED_MB", written)
            out.write(chunk)
    return written


# the first bytes of a shared library of each platform fmpy names
_MAGIC = {"linux64": (b"\x7fELF\x02",), "linux32": (b"\x7fELF\x01",),
          "darwin64": (b"\xcf\xfa\xed\xfe", b"\xca\xfe\xba\xbe"), "win64": (b"MZ",),
          "win32": (b"MZ",)}


def check_binary(path, md) -> None:
    """Refuse an FMU whose shared library for this platform is not one (an ELF file of
    the right class on Linux): loading it would only fail with the loader's message."""
    import fmpy

    from orchestrator.cosim.model_info import binary_path

    member = binary_path(md)
    with zipfile.ZipFile(path) as z, z.open(member) as f:
        head = f.read(8)
    magics = _MAGIC.get(fmpy.platform, ())
    if magics and not head.startswith(magics):
        raise ArchiveError(f"{path}: {member} is not a shared library for {fmpy.platform} "
                           f"(it starts with {head[:4]!r}); it cannot run here")
