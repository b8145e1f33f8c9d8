"""The source stamp inside each FMU we build: which sources it was built from, so a build
is skipped when nothing changed and a user's own FMU under one of our names is never
overwritten. Shared by the pythonfmu and the native build."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path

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
