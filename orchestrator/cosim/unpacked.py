"""Each FMU unpacked once per build, in a per-user cache keyed by its content.

``$XDG_CACHE_HOME/znn-cosim/unpacked/<sha256 of the .fmu>/`` holds the archive's files,
read-only. A folder is used only when it verifies against the archive itself: the same
member names and sizes, and each file's SHA-256 equal to that of the member it came from
(the archive is trusted: its SHA-256 is the key). A folder that verified keeps a stamp
beside it (``<sha256>.verified``, this user's, not writable by others) with the inode,
change time and size of each of its entries: while none of them changed, a later process
does not hash it again (no write, chmod or replacement keeps a change time). Anything
else (a partial copy, an edited file, a stray one, a folder not owned by this user or
writable by others) is replaced by a fresh extraction, written into a temporary folder
beside it and renamed into place, so parallel runs never see half a folder. A process
that drives the same FMU twice gets a private copy for the second instance, as before the
cache (a shared library is loaded once per path, and a model's globals would be shared).
An SSP archive is cached the same way (:func:`unpacked_archive`), in
``$XDG_CACHE_HOME/znn-cosim/ssp/``. Members and sizes are checked by ``archive.py`` before
anything is written.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path

from orchestrator.cosim.archive import extract, open_archive, regular_file

_IN_USE: dict[Path, int] = {}  # cache folder -> live units using it in this process
# folders this process verified or wrote, with the inode, change time and size of every
# entry then: a folder whose entries are all unchanged is not hashed again
_VERIFIED: dict[Path, tuple] = {}


def cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "znn-cosim" / "unpacked"


def _private(path: Path) -> bool:
    """Owned by this user and not writable by group or others."""
    try:
        st = path.lstat()
    except OSError:
        return False
    return (stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid()
            and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


def _sha256(path: Path) -> bytes:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.digest()


def verifies(folder: Path, archive: zipfile.ZipFile) -> bool:
    """``folder`` holds exactly the archive's files, each with the SHA-256 of the member
    it was extracted from."""
    if not _private(folder):
        return False
    want = {i.filename.rstrip("/"): i for i in archive.infolist() if not i.is_dir()}
    found = set()
    for dirpath, dirnames, filenames in os.walk(folder):
        for d in dirnames:
            if Path(dirpath, d).is_symlink():
                return False
        for name in filenames:
            p = Path(dirpath, name)
            rel = p.relative_to(folder).as_posix()
            info = want.get(rel)
            if info is None or p.is_symlink() or p.stat().st_size != info.file_size \
                    or _sha256(p) != hashlib.sha256(archive.read(info)).digest():
                return False
            found.add(rel)
    return found == set(want)


def _read_only(folder: Path) -> None:
    for dirpath, _, filenames in os.walk(folder):
        for name in filenames:
            os.chmod(Path(dirpath, name), 0o444)
    for dirpath, dirnames, _ in os.walk(folder, topdown=False):
        for d in dirnames:
            os.chmod(Path(dirpath, d), 0o555)
    os.chmod(folder, 0o555)


def remove(folder: Path) -> None:
    """Delete a (read-only) cache folder."""
    if not folder.exists():
        return
    for dirpath, _, _ in os.walk(folder):
        os.chmod(dirpath, 0o700)
    shutil.rmtree(folder, ignore_errors=True)


def _extract(archive: zipfile.ZipFile, dest: Path) -> None:
    extract(archive, dest, archive.filename)  # members and sizes checked (archive.py)


def unpacked(fmu: Path) -> tuple[Path, bool]:
    """(folder, shared): the verified cache folder of ``fmu`` (shared = True; release it
    with :func:`release`), or a private temporary copy (shared = False) when this process
    uses the cache folder already or the cache is not writable."""
    fmu = regular_file(fmu, "FMU")
    folder = cache_root() / _sha256(fmu).hex()
    with open_archive(fmu) as archive:
        if _IN_USE.get(folder):
            return _private_copy(archive), False
        try:
            _fill(archive, folder)
        except OSError:
            return _private_copy(archive), False
    _IN_USE[folder] = _IN_USE.get(folder, 0) + 1
    return folder, True


def unpacked_archive(path: Path, kind: str = "SSP") -> Path:
    """The verified, read-only per-user cache folder of archive ``path`` (an SSP's:
    ``$XDG_CACHE_HOME/znn-cosim/ssp/<sha256>``); when the cache is not writable, a private
    temporary copy removed at exit."""
    path = regular_file(path, kind)
    folder = cache_root().parent / kind.lower() / _sha256(path).hex()
    with open_archive(path, kind) as archive:
        try:
            _fill(archive, folder)
        except OSError:
            tmp = _private_copy(archive)
            atexit.register(shutil.rmtree, tmp, True)
            return tmp
    return folder


def _fill(archive: zipfile.ZipFile, folder: Path) -> None:
    """Make ``folder`` a verified copy of ``archive``: kept when it verifies, else
    extracted anew beside it and renamed into place. OSError when the cache is not
    writable."""
    if _still_verified(folder):
        return
    if not verifies(folder, archive):
        root = folder.parent
        root.mkdir(parents=True, exist_ok=True, mode=0o700)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name[:16]}.", dir=root))
        try:
            _extract(archive, tmp)
            _read_only(tmp)
            remove(folder)  # one that did not verify
            try:
                os.rename(tmp, folder)
            except OSError:  # another process renamed its copy first
                if not verifies(folder, archive):
                    raise
        finally:
            remove(tmp)
    try:
        _VERIFIED[folder] = _identity(folder)
    except OSError:
        _VERIFIED.pop(folder, None)
        return
    _write_stamp(folder, _VERIFIED[folder])


def _identity(folder: Path) -> tuple:
    """Every entry's path, inode, change time and size: any write, chmod, rename, removal
    or addition changes it."""
    entries = []
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in (".", *dirnames, *filenames):
            st = os.lstat(os.path.join(dirpath, name))
            entries.append((dirpath, name, st.st_ino, st.st_ctime_ns, st.st_size))
    return tuple(entries)


def _still_verified(folder: Path) -> bool:
    """Verified by this process, or by an earlier one of this user's (its stamp), and not
    changed since."""
    try:
        now = _identity(folder)
        if not _private(folder):
            return False
        if _VERIFIED.get(folder) != now and _stamped(folder) != now:
            return False
    except OSError:
        return False
    _VERIFIED[folder] = now
    return True


def _stamp(folder: Path) -> Path:
    return folder.with_name(folder.name + ".verified")


def _stamped(folder: Path) -> tuple | None:
    """The identity a stamp of this user's recorded for ``folder`` (none from a file that
    another user owns or may write)."""
    stamp = _stamp(folder)
    try:
        st = stamp.lstat()
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() \
                or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) or st.st_size > 1 << 20:
            return None
        return tuple(tuple(e) for e in json.loads(stamp.read_text()))
    except (OSError, ValueError, TypeError):
        return None


def _write_stamp(folder: Path, identity: tuple) -> None:
    """Record that ``folder`` verified as it is now (renamed into place; best effort)."""
    tmp = folder.with_name(f".{folder.name}.{os.getpid()}.verified")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o600)
        with os.fdopen(fd, "w") as f:
            json.dump(identity, f)
        os.replace(tmp, _stamp(folder))
    except OSError:
        tmp.unlink(missing_ok=True)


def _private_copy(archive: zipfile.ZipFile) -> Path:
    tmp = Path(tempfile.mkdtemp(prefix="znn_fmu_"))
    try:
        _extract(archive, tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return tmp


def release(folder: Path) -> None:
    n = _IN_USE.get(folder, 0) - 1
    if n > 0:
        _IN_USE[folder] = n
    else:
        _IN_USE.pop(folder, None)
