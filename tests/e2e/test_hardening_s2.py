"""Issue [S], second half: archives (FMU, SSP) and serialized states from someone else
cannot write outside their place, run code, or exhaust the machine; each is refused with
exit 2 and one message naming the file (and the member, component or variable). The
archives are built in each test from our real FMUs and a real exported SSP."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import time
import zipfile
import zlib
from pathlib import Path

import pytest

from tests.input_errors import assert_input_error

ROOT = Path(__file__).resolve().parents[2]
GIB = 1 << 30


def cli(*args: str, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env={**os.environ, **(env or {})})



@pytest.fixture
def cache(tmp_path) -> dict:
    """A private XDG cache for the subprocesses (and this process)."""
    return {"XDG_CACHE_HOME": str(tmp_path / "cache")}


def rebuild(src: Path, dest: Path, *, drop=(), replace: dict | None = None,
            add: dict | None = None) -> Path:
    """``dest``: the archive ``src`` with members ``drop`` left out, ``replace`` (name ->
    bytes) rewritten and ``add`` (name or ZipInfo -> bytes) appended."""
    replace = replace or {}
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for info in zin.infolist():
            if info.filename in drop:
                continue
            z.writestr(info.filename, replace.get(info.filename, zin.read(info)))
        for name, data in (add or {}).items():
            z.writestr(name, data)
    return dest


def symlink_member(name: str, target: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info


def add_bomb(path: Path, name: str, size: int = GIB, declared: int | None = None) -> None:
    """Append member ``name`` of ``size`` zero bytes, deflated to about size / 1000: the
    1 MiB block after a full flush compresses the same every time, so it is repeated. Its
    central directory says ``declared`` bytes (default: the truth)."""
    block = bytes(1 << 20)
    co = zlib.compressobj(9, zlib.DEFLATED, -15)
    unit = co.compress(block) + co.flush(zlib.Z_FULL_FLUSH)
    raw = unit * (size >> 20) + co.flush()
    crc = 0
    for _ in range(size >> 20):
        crc = zlib.crc32(block, crc)
    with zipfile.ZipFile(path, "a") as z:
        info = zipfile.ZipInfo(name)
        z.writestr(info, raw)  # stored as written; the central directory says deflated
        info.compress_type, info.CRC = zipfile.ZIP_DEFLATED, crc
        info.file_size = size if declared is None else declared


def md_of(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return z.read("modelDescription.xml").decode()


def scenario(tmp_path: Path, fmu: str, extra: str = "") -> Path:
    path = tmp_path / "one.toml"
    path.write_text(f'[simulation]\nstart = 0.0\nstop = 0.01\nstep = 0.001\n'
                    f'[components.path]\nfmu = "{fmu}"\n{extra}')
    return path


# --- SSP archives ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def exported_ssp(tmp_path_factory, project_fmus) -> Path:
    out = tmp_path_factory.mktemp("ssp") / "circle.ssp"
    proc = cli("export", "paper_circle_causal", "-o", str(out), "--stop-time", "0.02")
    assert proc.returncode == 0, proc.stderr
    return out


def edited_ssd(src: Path, dest: Path, old: str, new: str, **kw) -> Path:
    with zipfile.ZipFile(src) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    assert old in ssd
    return rebuild(src, dest, replace={"SystemStructure.ssd": ssd.replace(old, new, 1).encode()},
                   **kw)


def test_a_sound_ssp_validates(exported_ssp, cache):  # sanity: the fixture is sound
    proc = cli("validate", str(exported_ssp), env=cache)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("source", ["../../x/Path.fmu", "/tmp/x/Path.fmu",
                                    "file:///tmp/x/Path.fmu"])
def test_an_ssp_source_outside_its_archive_is_refused(source, exported_ssp, tmp_path, cache):
    bad = edited_ssd(exported_ssp, tmp_path / "bad.ssp", 'source="resources/Path.fmu"',
                     f'source="{source}"')
    assert_input_error(cli("validate", str(bad), env=cache), str(bad), "component 'path'",
                       f"source {source!r} is outside the archive")


def test_an_ssp_with_a_symlink_member_is_refused(exported_ssp, tmp_path, cache):
    bad = edited_ssd(exported_ssp, tmp_path / "link.ssp", 'source="resources/Path.fmu"',
                     'source="resources/Link.fmu"',
                     add={symlink_member("resources/Link.fmu", "/etc/passwd"): b"/etc/passwd"})
    assert_input_error(cli("validate", str(bad), env=cache), str(bad),
                       "member 'resources/Link.fmu' is a symbolic link")
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").rglob("Link.fmu"))


def test_a_planted_shared_ssp_folder_is_not_used(exported_ssp, tmp_path, cache):
    # the folder the old reader trusted by name: $TMPDIR/znn-cosim-ssp/<hash>
    digest = hashlib.sha256(exported_ssp.read_bytes()).hexdigest()[:16]
    planted = Path(tempfile.gettempdir()) / "znn-cosim-ssp" / digest
    if planted.exists():
        pytest.skip(f"{planted} exists already (not ours to remove)")
    try:
        planted.mkdir(parents=True)  # an empty folder of the same hash first
        assert cli("validate", str(exported_ssp), env=cache).returncode == 0
        (planted / "SystemStructure.ssd").write_text("<planted/>")
        proc = cli("validate", str(exported_ssp), env=cache)
        assert proc.returncode == 0, proc.stderr
    finally:
        shutil.rmtree(planted, ignore_errors=True)
        if not any(planted.parent.iterdir()):
            planted.parent.rmdir()


def test_the_ssp_cache_is_private_and_verified_by_content(exported_ssp, tmp_path, cache):
    assert cli("validate", str(exported_ssp), env=cache).returncode == 0
    root = tmp_path / "cache" / "znn-cosim" / "ssp"
    [folder] = [p for p in root.iterdir() if p.is_dir()]
    assert folder.name == hashlib.sha256(exported_ssp.read_bytes()).hexdigest()
    assert {p.name for p in root.iterdir()} == {folder.name, f"{folder.name}.verified"}
    assert root.stat().st_mode & 0o077 == 0 and folder.stat().st_uid == os.getuid()
    ssd = folder / "SystemStructure.ssd"  # tampered with: replaced, not used
    os.chmod(folder, 0o700)
    os.chmod(ssd, 0o600)
    ssd.write_text(ssd.read_text().replace('name="path"', 'name="elsewhere"'))
    proc = cli("validate", str(exported_ssp), env=cache)
    assert proc.returncode == 0, proc.stderr
    assert 'name="path"' in ssd.read_text()


def test_an_ssp_zip_bomb_is_refused_before_writing(exported_ssp, tmp_path, cache):
    bomb = rebuild(exported_ssp, tmp_path / "bomb.ssp")
    add_bomb(bomb, "resources/zeros.bin")
    assert bomb.stat().st_size < 4 << 20
    t0 = time.perf_counter()
    assert_input_error(cli("validate", str(bomb), env=cache), str(bomb),
                       "ZNN_COSIM_MAX_UNPACKED_MB")
    assert time.perf_counter() - t0 < 30
    written = sum(p.stat().st_size for p in (tmp_path / "cache").rglob("*") if p.is_file()) \
        if (tmp_path / "cache").exists() else 0
    assert written == 0


# --- FMU archives ---------------------------------------------------------------------------
@pytest.mark.parametrize("member, words", [
    ("/tmp/evil.txt", "is an absolute path"),
    ("resources/../../evil.txt", "has a '..' part"),
    (symlink_member("resources/link", "/etc/passwd"), "is a symbolic link"),
])
def test_an_fmu_member_outside_its_place_is_refused(member, words, tmp_path, project_fmus,
                                                    cache):
    bad = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu", add={member: b"x"})
    name = member if isinstance(member, str) else member.filename
    for proc in (cli("info", str(bad), env=cache),
                 cli("run", str(scenario(tmp_path, bad.name)), "--out", str(tmp_path / "o"),
                     env=cache)):
        assert_input_error(proc, str(bad), f"member {name!r}", words)
    assert not (tmp_path / "evil.txt").exists() and not Path("/tmp/evil.txt").exists()


def test_an_fmu_zip_bomb_is_refused_before_writing(tmp_path, project_fmus, cache):
    bomb = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu")
    add_bomb(bomb, "resources/zeros.bin")
    assert bomb.stat().st_size < 4 << 20
    assert_input_error(cli("info", str(bomb), env=cache), str(bomb), "unpacked archive",
                       "ZNN_COSIM_MAX_UNPACKED_MB")
    from orchestrator.cosim.archive import ArchiveError
    from orchestrator.cosim.unpacked import unpacked

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        with pytest.raises(ArchiveError, match="above the limit"):
            unpacked(bomb)  # the run's path: nothing written either
    assert not any(p.is_file() for p in (tmp_path / "cache").rglob("*")) \
        if (tmp_path / "cache").exists() else True


def test_a_member_that_under_declares_its_size_stops_at_its_declared_size(tmp_path,
                                                                       project_fmus, cache):
    """A member whose central directory says 1000 bytes and whose data inflates to
    64 MiB: the declared sizes pass, the extraction stops it (no more than its declared
    size is written), and the run is an input error naming the archive and the member."""
    from orchestrator.cosim.archive import ArchiveError
    from orchestrator.cosim.unpacked import unpacked

    liar = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu")
    add_bomb(liar, "resources/zeros.bin", size=64 << 20, declared=1000)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        with pytest.raises(ArchiveError, match=r"Path\.fmu: member 'resources/zeros\.bin'"):
            unpacked(liar)
    written = sum(p.stat().st_size for p in (tmp_path / "cache").rglob("*") if p.is_file()) \
        if (tmp_path / "cache").exists() else 0
    assert written < 1 << 20
    sc = scenario(tmp_path, str(liar))
    assert_input_error(cli("run", str(sc), "--out", str(tmp_path / "run"), "-q", env=cache),
                       str(liar), "resources/zeros.bin")


def test_too_many_members_and_the_limits_env(tmp_path, project_fmus, cache):
    many = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu",
                   add={f"resources/{i}.txt": b"" for i in range(50)})
    assert_input_error(cli("info", str(many), env={**cache, "ZNN_COSIM_MAX_ENTRIES": "20"}),
                       str(many), "ZNN_COSIM_MAX_ENTRIES")
    assert cli("info", str(many), env=cache).returncode == 0  # within the default
    assert_input_error(cli("info", str(many), env={**cache, "ZNN_COSIM_MAX_XML_MB": "0.001"}),
                       "modelDescription.xml", "ZNN_COSIM_MAX_XML_MB")
    assert_input_error(cli("info", str(many), env={**cache, "ZNN_COSIM_MAX_ENTRIES": "lots"}),
                       "ZNN_COSIM_MAX_ENTRIES='lots'")


def test_a_huge_attribute_in_a_small_model_description_is_refused_quickly(tmp_path,
                                                                          project_fmus):
    from orchestrator.cosim.model_info import ModelInfoError, from_fmu

    md = md_of(project_fmus / "Path.fmu").replace('description="', 'description="'
                                                  + "1" * (64 << 20), 1)
    bad = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu",
                  replace={"modelDescription.xml": md.encode()})
    assert bad.stat().st_size < 1 << 20
    t0 = time.perf_counter()
    with pytest.raises(ModelInfoError, match="modelDescription.xml is 67,1.*above the limit"):
        from_fmu(bad)
    assert time.perf_counter() - t0 < 1.0
    assert_input_error(cli("validate", str(scenario(tmp_path, bad.name))), str(bad),
                       "ZNN_COSIM_MAX_XML_MB")


@pytest.mark.parametrize("kind", ["/dev/zero", "fifo", "folder"])
def test_an_fmu_path_that_is_not_a_regular_file_is_refused_at_once(kind, tmp_path):
    if kind == "fifo":
        path = tmp_path / "Pipe.fmu"
        os.mkfifo(path)
    elif kind == "folder":
        path = tmp_path / "Dir.fmu"
        path.mkdir()
        (path / "modelDescription.xml").write_text("<x/>")
    else:
        path = Path(kind)
    sc = scenario(tmp_path, str(path))
    for proc in (cli("info", str(path), timeout=60), cli("validate", str(sc), timeout=60)):
        assert_input_error(proc, str(path))
        assert "regular file" in proc.stderr or "a folder" in proc.stderr, proc.stderr


def test_a_binary_that_is_not_a_library_is_refused(tmp_path, project_fmus):
    bad = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu",
                  replace={"binaries/linux64/Path.so": b"#!/bin/sh\necho hi\n"})
    assert_input_error(cli("info", str(bad)), str(bad), "binaries/linux64/Path.so",
                       "not a shared library")


def test_a_library_without_the_fmi_functions_is_an_input_error(tmp_path, project_fmus):
    from components.fmu.native.build import compiler, host_platform

    src = tmp_path / "empty.c"
    src.write_text("int not_an_fmu = 1;\n")
    lib = tmp_path / "empty.so"
    try:
        subprocess.run([*compiler(host_platform()), "-shared", "-fPIC", str(src), "-o",
                        str(lib)], check=True, capture_output=True, timeout=120)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"no C compiler here: {exc}")
    bad = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu",
                  replace={"binaries/linux64/Path.so": lib.read_bytes()})
    proc = cli("run", str(scenario(tmp_path, bad.name)), "--out", str(tmp_path / "o"))
    assert_input_error(proc, str(bad), "does not export fmi2Instantiate")


def test_duplicate_variable_names_fail_validate(tmp_path, project_fmus):
    md = md_of(project_fmus / "Path.fmu")
    first = re.search(r"<ScalarVariable .*?</ScalarVariable>", md, re.S)[0]
    twice = first.replace('valueReference="0"', 'valueReference="999"')
    md = md.replace("</ModelVariables>", twice + "\n</ModelVariables>", 1)
    bad = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu",
                  replace={"modelDescription.xml": md.encode()})
    assert_input_error(cli("validate", str(scenario(tmp_path, bad.name))), str(bad),
                       "variable 'Pd[1]' is declared twice")


@pytest.mark.parametrize("tool", ["another tool 1.0", None])
def test_a_foreign_fmu_named_like_ours_gets_no_range_checks_of_ours(tool, tmp_path,
                                                                    project_fmus):
    md = md_of(project_fmus / "Path.fmu")
    if tool:
        md = re.sub(r'generationTool="[^"]*"', f'generationTool="{tool}"', md)
    gain = ('<ScalarVariable name="gain" valueReference="900" causality="parameter" '
            'variability="fixed" initial="exact"><Real start="1.0"/></ScalarVariable>')
    md = md.replace("</ModelVariables>", gain + "\n</ModelVariables>", 1)
    bad = rebuild(project_fmus / "Path.fmu", tmp_path / "Path.fmu",
                  replace={"modelDescription.xml": md.encode()})
    sc = scenario(tmp_path, bad.name, "[components.path.parameters]\ngain = 2.0\n")
    proc = cli("validate", str(sc))
    assert proc.returncode == 0, proc.stderr


# --- no pickle: a serialized state runs nothing ---------------------------------------------
class _Opens:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_crafted_state_blob_runs_nothing(python_fmu_dir, tmp_path):
    import pickle  # only to build the blob an attacker would send

    from orchestrator.cosim.fmu_unit import FmuUnit

    marker = tmp_path / "ran"
    blob = pickle.dumps({"vals": [], "state": _Opens(marker)})
    unit = FmuUnit("c", python_fmu_dir / "ZnnController.fmu")
    try:
        unit.setup(0.0, {})
        good = unit.serialize_state(unit.get_state())
        assert good.startswith(b"znn-cosim state 1\n")
        with pytest.raises(Exception, match="not a serialised"):
            unit.set_state(blob)
        assert not marker.exists()
    finally:
        unit.close()
    other = FmuUnit("c2", python_fmu_dir / "ZnnController.fmu")
    try:
        other.setup(0.0, {})
        other.set_state(good)  # our own layout restores
    finally:
        other.close()


def test_no_pickle_or_eval_in_the_sources():
    """Nothing imports a pickle module or calls ``Connection.recv()`` (which unpickles): the
    writer child's socket carries bytes, and its start (exec'd) JSON only."""
    bad = re.compile(r"\b(pickle\.\w|marshal\.loads?|shelve\.|yaml\.load\(|eval\(|exec\()"
                     r"|\b(import|from) +(c?pickle|dill|cloudpickle)\b|\.recv\(\)")
    hits = [f"{p.relative_to(ROOT)}:{i}" for folder in ("components", "orchestrator")
            for p in (ROOT / folder).rglob("*.py")
            for i, line in enumerate(p.read_text().splitlines(), 1) if bad.search(line)]
    assert hits == []


# --- the scheduler's connect time is bounded ------------------------------------------------
def test_a_closed_scheduler_port_is_an_input_error_quickly(tmp_path, project_fmus):
    import socket

    pytest.importorskip("distributed")
    with socket.socket() as s:  # a port nobody listens on: bound, never listening
        s.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
        spec = tmp_path / "spec.toml"
        spec.write_text('scenario = "paper_circle"\nstop_time = 0.01\n'
                        '[axes]\n"controller.gamma" = [1.0]\n')
        t0 = time.perf_counter()
        proc = cli("sweep", str(spec), "--out", str(tmp_path / "o"), "-q", "--scheduler",
                   address, "--connect-timeout", "1", timeout=120)
        elapsed = time.perf_counter() - t0
    assert_input_error(proc, address, "within 1 s")
    assert elapsed < 20, elapsed


# --- disk full ------------------------------------------------------------------------------
@pytest.fixture
def small_disk(tmp_path):
    """A 5 MB tmpfs (root only; skipped with the reason elsewhere)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=5m", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {proc.stderr.strip() or 'not root'}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.mark.parametrize("cores", ["all", "one"])
def test_a_full_disk_ends_the_run_with_exit_1_naming_the_file(small_disk, tmp_path,
                                                            project_fmus, cores):
    """On one core too the sinks run in the writer child, which the run kills if it blocks
    for good (Rerun on a full disk can): then the message names the folder, else the
    file the sink failed on."""
    import signal

    from orchestrator.run.recover import mcap_complete
    from orchestrator.run.runner import LOCK_NAME

    pin = []
    if cores == "one":
        if shutil.which("taskset") is None:
            pytest.skip("no taskset here to run on one core")
        pin = ["taskset", "-c", str(min(os.sched_getaffinity(0)))]
    out = small_disk / "run"
    proc = subprocess.Popen([*pin, sys.executable, "-m", "orchestrator.cli", "run", "--out",
                             str(out), "-q", "--stop-time", "2000", "--every", "20"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        _, err = proc.communicate(timeout=180)  # the stuck bound is 60 s
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the master and its writer child
        proc.communicate()
        pytest.fail("the run hung on a full disk")
    assert proc.returncode == 1, err
    [message] = [ln for ln in err.splitlines() if ln.startswith("error: ")]  # ours, not Rerun's
    assert "No space left on device" in message, err
    assert str(out / "run.") in message or f"({out}: No space left" in message, err
    assert "Traceback" not in err
    assert not (out / LOCK_NAME).exists()
    assert not (out / "summary.json").exists()  # not half a summary
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    rec = cli("recover", str(copy))
    assert rec.returncode == 0, rec.stderr
    assert mcap_complete(copy / "run.mcap") > 0  # readable up to its last complete chunk
    assert (copy / "summary.json").is_file()


def test_a_write_error_other_than_a_full_disk_ends_the_run_the_same_way(tmp_path,
                                                                     project_fmus):
    """EFBIG (a 4 MiB file-size limit, which the writer child inherits): exit 1, the error
    names the file and the cause, the summary says so, and recover completes the files."""
    import resource

    from orchestrator.run.recover import mcap_complete

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (4 << 20, 4 << 20))

    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "--out", str(out),
                           "-q", "--stop-time", "2000", "--every", "20"], cwd=ROOT,
                          capture_output=True, text=True, timeout=180, preexec_fn=limit)
    assert proc.returncode == 1, proc.stderr
    [message] = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    assert "File too large" in message and str(out / "run.") in message, proc.stderr
    assert "Traceback" not in proc.stderr
    summary = json.loads((out / "summary.json").read_text())  # small: under the limit
    assert summary["status"] == "error" and "File too large" in summary["error"]
    assert cli("recover", str(out)).returncode == 0
    assert mcap_complete(out / "run.mcap") > 0


# --- locks and processes --------------------------------------------------------------------
def test_run_overwrite_refuses_a_folder_a_recover_holds(tmp_path, project_fmus):
    import fcntl

    out = tmp_path / "run"
    sc = scenario(tmp_path, str(project_fmus / "Path.fmu"))
    assert cli("run", str(sc), "--out", str(out), "-q").returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    fd = os.open(out, os.O_RDONLY)  # what a recover at work holds
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        proc = cli("run", str(sc), "--out", str(out), "-q", "--overwrite")
    finally:
        os.close(fd)
    assert_input_error(proc, str(out), "a recover is working on it")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert cli("run", str(sc), "--out", str(out), "-q", "--overwrite").returncode == 0


def _children(pid: int) -> set[int]:
    found = set()
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        found |= {int(c) for c in task.read_text().split()}
    return found


def test_a_killed_sweep_leaves_no_worker_running(tmp_path):
    import signal

    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "paper_circle"\nstop_time = 2000.0\ninprocess = true\n'
                    '[axes]\n"controller.gamma" = [1.0, 2.0]\n')
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "sweep", str(spec),
                             "--out", str(tmp_path / "o"), "-q", "--workers", "2"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
            workers = _children(proc.pid)
        assert len(workers) >= 2, "the workers did not start"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists() and
                                                  "Z" not in _state(w) for w in workers):
            time.sleep(0.2)
        alive = [w for w in workers if Path(f"/proc/{w}").exists() and "Z" not in _state(w)]
        assert alive == [], "workers outlived the killed sweep"
    finally:
        for w in workers:
            try:
                os.kill(w, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "Z"


# --- a kernel built outside a cache that is not ours alone leaves nothing behind ---------------
def test_a_kernel_cache_others_can_write_is_not_used_and_its_stand_in_is_removed(tmp_path):
    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "TMPDIR": str(tmp)}
    code = ("from orchestrator.cosim import kernel; lib = kernel.library(); "
            "print(lib._name)")
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, timeout=120, cwd=ROOT)
    assert first.returncode == 0, first.stderr
    cached = Path(first.stdout.strip())
    assert cached.is_relative_to(cache)
    cached.chmod(0o666)  # anyone may replace it now: not to be loaded
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                            text=True, timeout=120, cwd=ROOT)
    assert second.returncode == 0, second.stderr
    loaded = Path(second.stdout.strip())
    assert loaded.is_relative_to(tmp) and loaded.name == "kernel.so"
    assert list(tmp.iterdir()) == []  # its folder went once the library was loaded
