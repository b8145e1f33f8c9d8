"""The source stamp inside each FMU we build: which sources it was built from, so a build
is skipped when nothing changed and a user's own FMU under one of our names is never
overwritten. Shared by the pythonfmu and the native build."""

from __future__ import annotations

import contextlib
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; two builds of one FMU both finish
    fcntl = None

HASH_FILE = "znn_source.sha256"  # in resources/


def stored_hash(fmu: Path) -> str | None:
    """The source hash inside a built FMU, or None (missing, not ours, unreadable)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read(f"resources/{HASH_FILE}").decode().strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None


def keep_existing(target: Path, digest: str, force: bool,
                  log: Callable[[str], None] | None = None, flavour: str = "") -> bool:
    """Whether ``target`` stays as it is: built by us from the same sources (``digest``), or
    not built by us at all (a user's own FMU under one of our names is never overwritten).
    ``force`` rebuilds ours and replaces theirs."""
    if force:
        return False
    stored = stored_hash(target)
    if stored == digest:
        if log:
            log(f"{target}: up to date{flavour}")
        return True
    if target.exists() and stored is None:
        if log:
            log(f"{target}: not ours, left as it is (use force to replace it)")
        return True
    return False


@contextlib.contextmanager
def build_lock(target: Path) -> Iterator[None]:
    """Held while ``target`` is checked and built: a second process building the same FMU
    (two runs, or test workers, on a fresh checkout) waits, then finds it up to date. The
    lock is the hidden file ``.<name>.lock`` beside the FMU."""
    lock = None
    if fcntl is not None:
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            lock = open(target.parent / f".{target.stem}.lock", "a")
        except OSError:  # a read-only folder of up-to-date FMUs builds nothing: no lock needed
            pass
    if lock is None:
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
