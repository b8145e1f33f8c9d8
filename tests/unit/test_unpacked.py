"""The FMU unpack cache: a folder is reused only when it verifies against the archive."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pytest

from orchestrator.cosim import unpacked as up


@pytest.fixture
def archive(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    path = tmp_path / "M.fmu"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        z.writestr("binaries/linux64/M.so", b"\x7fELF" + bytes(100))
        z.writestr("resources/a.txt", "a")
    return path


def _use(path):
    folder, shared = up.unpacked(path)
    up.release(folder) if shared else up.remove(folder)
    return folder, shared


def test_unpacked_once_then_reused(archive):
    folder, shared = _use(archive)
    assert shared and folder.parent == up.cache_root()
    assert (folder / "resources" / "a.txt").read_text() == "a"
    assert folder.stat().st_uid == os.getuid() and folder.stat().st_mode & 0o222 == 0
    inode = folder.stat().st_ino
    again, _ = _use(archive)
    assert again == folder and again.stat().st_ino == inode  # not extracted anew


@pytest.mark.parametrize("later", [False, True], ids=["this-process", "a-later-process"])
@pytest.mark.parametrize("damage", ["edit", "extra", "missing", "writable"])
def test_a_folder_that_does_not_verify_is_replaced(archive, damage, later, monkeypatch):
    folder, _ = _use(archive)
    if later:  # what it knows: only the stamp
        monkeypatch.setattr(up, "_VERIFIED", {})
    for dirpath, _, _ in os.walk(folder):
        os.chmod(dirpath, 0o755)
    target = folder / "resources" / "a.txt"
    if damage == "edit":
        os.chmod(target, 0o644)
        target.write_text("b")  # same size, other content
    elif damage == "extra":
        (folder / "resources" / "b.txt").write_text("b")
    elif damage == "missing":
        os.chmod(target, 0o644)
        target.unlink()
    else:
        os.chmod(folder, 0o777)
    with zipfile.ZipFile(archive) as z:
        assert not up.verifies(folder, z)
    again, shared = _use(archive)
    assert shared and again == folder
    with zipfile.ZipFile(archive) as z:
        assert up.verifies(folder, z)
    assert (folder / "resources" / "a.txt").read_text() == "a"
    assert not (folder / "resources" / "b.txt").exists()


def test_a_second_user_in_the_process_gets_a_private_copy(archive):
    first, shared = up.unpacked(archive)
    try:
        second, shared2 = up.unpacked(archive)
        assert shared and not shared2 and second != first
        assert (second / "resources" / "a.txt").read_text() == "a"
        up.remove(second)
    finally:
        up.release(first)
    third, shared3 = up.unpacked(archive)
    up.release(third)
    assert shared3 and third == first


def test_the_key_is_the_content(archive, tmp_path):
    folder, _ = _use(archive)
    other = tmp_path / "N.fmu"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
    folder2, _ = _use(other)
    assert folder2 != folder and Path(folder2).name != Path(folder).name


def _count_verifies(monkeypatch) -> list:
    calls = []
    real = up.verifies
    monkeypatch.setattr(up, "verifies", lambda *a: calls.append(a) or real(*a))
    return calls


def test_a_later_process_trusts_the_stamp_of_an_unchanged_folder(archive, monkeypatch):
    """Verified once, by content; a later process (nothing in memory) checks only that no
    entry changed, and hashes nothing."""
    folder, _ = _use(archive)
    assert up._stamp(folder).is_file()
    monkeypatch.setattr(up, "_VERIFIED", {})
    calls = _count_verifies(monkeypatch)
    again, shared = _use(archive)
    assert shared and again == folder and calls == []


@pytest.mark.parametrize("stamp", ["writable by others", "garbage", "a link", "missing"])
def test_a_stamp_that_cannot_be_trusted_means_hashing_again(archive, monkeypatch, tmp_path,
                                                           stamp):
    folder, _ = _use(archive)
    path = up._stamp(folder)
    if stamp == "writable by others":
        os.chmod(path, 0o666)
    elif stamp == "garbage":
        path.write_text("[[1, 2")
    elif stamp == "a link":
        real = tmp_path / "elsewhere.json"
        real.write_bytes(path.read_bytes())
        path.unlink()
        path.symlink_to(real)
    else:
        path.unlink()
    monkeypatch.setattr(up, "_VERIFIED", {})
    calls = _count_verifies(monkeypatch)
    again, shared = _use(archive)
    assert shared and again == folder and len(calls) == 1  # verified by content
    assert up._stamped(folder) == up._identity(folder)  # and stamped anew
