"""One run into a run folder: scenario copy, run.rrd, run.mcap and summary.json.

The folder is ``logs/<scenario>-<UTC time>`` unless given. Sinks are opened before the first
step and closed on every exit path (success, FMU failure, Ctrl-C, SIGTERM), so the files
written so far stay readable.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from orchestrator.cosim.model_info import status_name
from orchestrator.cosim.scenario import PROJECT_ROOT, ScenarioError
from orchestrator.cosim.scenario.model import is_source_checkout
from orchestrator.cosim.units import UnitError
from orchestrator.run.recording import json_safe, make_run_info
from orchestrator.run.session import Simulation
from orchestrator.run.signals import DEFERRED, NOTED
from orchestrator.run.sinks import SinkSpec

# run folders: the project's logs/, or logs/ in the working folder for an installed package
LOG_DIR = PROJECT_ROOT / "logs" if is_source_checkout() else Path.cwd() / "logs"


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM, raised between blocks of steps (never inside an FMU: pythonfmu
    slaves run in this interpreter, and an exception raised inside one turns into
    fmi2Fatal)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


@contextmanager
def deferred_signals():
    """Turn SIGINT/SIGTERM into a flag that the run loop checks after each block. Nested
    uses share the outer flag, so a signal between setup and the run loop is not lost. A
    signal the process ignores (started so: a background job of a script) stays ignored."""
    if DEFERRED:
        yield DEFERRED[0]
        return
    pending: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield pending
        return
    pending += NOTED  # one the CLI noted inside a finalizer or an import: this loop acts on it
    NOTED.clear()
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)
                if signal.getsignal(s) is not signal.SIG_IGN}
    for s in previous:
        signal.signal(s, lambda signum, frame: pending.append(signum))
    DEFERRED.append(pending)
    try:
        yield pending
    finally:
        DEFERRED.clear()
        for s, handler in previous.items():
            signal.signal(s, handler)


@dataclass
class RunResult:
    summary: dict[str, Any]
    folder: Path | None
    error: str | None

    @property
    def ok(self) -> bool:
        return self.error is None


def package_version() -> str:
    """The package's version (the one its metadata gives, single-sourced in
    ``orchestrator.__version__``; importing the metadata machinery costs every run)."""
    from orchestrator import __version__

    return __version__


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


LOCK_NAME = ".znn-cosim.lock"
RUN_FILES = ("scenario.toml", "summary.json", "run.rrd", "run.mcap", "fmu.log")


def run_folder(scenario_path: Path | None, out: Path | None, overwrite: bool = False
               ) -> RunFolder:
    """Claim the run folder (default ``logs/<scenario>-<UTC time>``); see :class:`RunFolder`."""
    if out is not None:
        folder = Path(out)
    else:
        stem = scenario_path.stem if scenario_path else "scenario"
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S-%f")
        folder = LOG_DIR / f"{stem}-{stamp}"
    return RunFolder(folder, overwrite)


def check_out_folder(path: Path, option: str = "--out") -> None:
    """ScenarioError unless ``path`` is a folder or can be created as one (checked before
    any run, so a study does not fail after its runs)."""
    path = Path(path)
    for p in (path, *path.parents):
        if p.exists() and not p.is_dir():
            what = "is a file" if p == path else f"cannot be created: {p} is a file"
            raise ScenarioError([f"{path} {what}, not a folder"], option)
        if p.exists():
            if not os.access(p, os.W_OK):
                raise ScenarioError([f"{path}: {p} is not writable"], option)
            return


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, owned by someone else
        return True
    return True


class RunFolder:
    """A run folder held by this process: created if missing, refused (ScenarioError) when
    it is a file, lies under a file, is in use by another run (a lock file holding that
    run's process id, removed by :meth:`release`) or is not empty. With ``overwrite`` a
    non-empty folder is reused: only the files a run writes (``RUN_FILES``) are replaced,
    anything else in it is left alone."""

    def __init__(self, path: Path, overwrite: bool = False):
        self.path = path
        where = "--out"
        check_out_folder(path, where)
        self.created = not path.exists()
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ScenarioError([f"cannot create {path}: {exc.strerror or exc}"], where) \
                from None
        self.lock = path / LOCK_NAME
        self._take_lock(overwrite, where)
        from orchestrator.run.recover import recover_holds

        try:  # after the lock: a recover starting now sees it and refuses
            if recover_holds(path):
                raise ScenarioError([f"{path}: a recover is working on it; run again when "
                                     "it ends, or give another --out"], where)
            others = sorted(p.name for p in path.iterdir() if p.name != LOCK_NAME)
            if others and not overwrite:
                shown = ", ".join(others[:5]) + (", ..." if len(others) > 5 else "")
                raise ScenarioError([f"{path} is not empty ({shown}); give a new folder, or "
                                     "--overwrite to replace the files of an earlier run "
                                     "there (other files are left alone)"], where)
            for name in RUN_FILES:  # an earlier run's files: none may survive into this one
                if name in others:
                    (path / name).unlink()
        except BaseException:  # refused: the lock goes, everything else stays as it was
            self.release()
            if self.created:
                self.path.rmdir()
            raise

    def _take_lock(self, overwrite: bool, where: str) -> None:
        text = f"{os.getpid()}\n"
        try:
            fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(self.lock.read_text().strip() or "0")
            except (OSError, ValueError):
                pid = 0
            if pid == 0 or _pid_alive(pid):  # 0: its owner is writing it right now
                raise ScenarioError([f"{self.path} is in use by another run (process "
                                     f"{pid or '?'}); give another --out"], where) from None
            if not overwrite:
                raise ScenarioError([f"{self.path} holds the lock of a run that did not "
                                     f"finish (process {pid}); --overwrite reuses the "
                                     "folder"], where) from None
            tmp = self.path / f"{LOCK_NAME}.{os.getpid()}"
            tmp.write_text(text)
            os.replace(tmp, self.lock)
            return
        except OSError as exc:
            raise ScenarioError([f"cannot write in {self.path}: {exc.strerror or exc}"],
                                where) from None
        with os.fdopen(fd, "w") as f:
            f.write(text)

    def release(self, discard: bool = False) -> None:
        """Remove the lock; ``discard``: also this run's files, and the folder if this run
        created it and nothing else is in it."""
        try:
            if self.lock.read_text().strip() == str(os.getpid()):
                self.lock.unlink()
        except OSError:
            pass
        if discard:
            for name in RUN_FILES:
                (self.path / name).unlink(missing_ok=True)
            if self.created:
                try:
                    self.path.rmdir()
                except OSError:  # not empty: something else is in it now
                    pass


class FmuLog:
    """``fmu.log`` in the run folder: every message the FMUs send through the FMI logger,
    one line each (unit, FMI status, category, message), flushed as it arrives."""

    def __init__(self, folder: Path):
        self._file = open(folder / "fmu.log", "a", encoding="utf-8")  # noqa: SIM115

    def __call__(self, unit: str, status: int, category: str, message: str) -> None:
        name = status_name(status)
        label = name.removeprefix("fmi2") if name else str(status)
        self._file.write(f"{unit}\t{label}\t{category}\t{message}\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _writer(spec: SinkSpec, writer: str | None, made_in_child: bool) -> tuple[list, str]:
    """([the sink, or the sinks in process], how they run) for ``execute``."""
    # the writer's machinery (multiprocessing, mmap) only for a run with sinks
    from orchestrator.run.sink_process import NamedErrors, SinkProcess, writer_launch

    writer = writer or writer_launch() or "in-process"
    if writer == "in-process":
        return [NamedErrors(s) for s in spec.make()], writer
    made_in_child = made_in_child or writer == "exec"
    return [SinkProcess(spec if made_in_child else spec.make(), spec.folder, writer)], writer


def execute(sim: Simulation, folder: Path | None, rerun: bool = True, mcap: bool = True,
            every: int = 1, progress: bool = False,
            writer: str | None = None, made_in_child: bool = False,
            prestarted=None) -> RunResult:
    """Run ``sim`` to its stop time with the sinks attached; never raises for a unit failure
    (the result carries the error), re-raises KeyboardInterrupt after closing everything.
    ``writer``: how the sinks run (``orchestrator.run.sink_process``): ``"fork"`` or
    ``"exec"`` (a writer child started so) or ``"in-process"``; by default as
    :func:`writer_launch` says. ``made_in_child``: a forked child makes them, so this
    process never imports their libraries (for a process of one run: each child imports
    them anew, where a child forked from a process that has them starts with them); an
    exec'd child always does. ``prestarted``: a writer child ``sink_launch.prestart``
    forked before the run was set up (the CLI does), given this run's sinks, or stopped
    when the run has none."""
    sc = sim.scenario
    master = sim.master
    sinks: list = []
    if folder is not None and (rerun or mcap):
        spec = SinkSpec(folder, rerun, mcap, every)
        if prestarted is not None:
            from orchestrator.run.sink_process import SinkProcess

            sinks, writer = [SinkProcess.adopt(prestarted, spec, folder)], "fork"
        else:
            sinks, writer = _writer(spec, writer, made_in_child)
    else:
        writer = None
        if prestarted is not None:
            prestarted.cancel()
    fmu_hashes = {s.name: sha256(s.fmu) for s in sc.components.values() if s.fmu}
    info = make_run_info(master, scenario_text=sc.text, parameters=sim.parameters,
                         fmu_sha256=fmu_hashes, package_version=package_version(),
                         log_signals=tuple(sc.logging.get("signals", ())))
    if folder is not None:
        (folder / "scenario.toml").write_text(sc.text)
    opened = []
    error: str | None = None
    bar = None
    before = {u.name: u.timing() for u in sim.units}  # setup and calibration not counted
    wall = time.perf_counter()
    try:
        for sink in sinks:
            sink.open(info)
            opened.append(sink)
            master.observe(sink)
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=master.n_steps + 1, unit="tick", delay=1.0, mininterval=0.25,
                       desc=sc.path.stem if sc.path else "run", leave=False)
            master.observe(_Progress(bar))
        with deferred_signals() as pending:
            sim.run(on_block=_on_block(pending))
    except UnitError as exc:
        error = str(exc)
    except KeyboardInterrupt:  # Interrupted, or a Ctrl-C outside the run loop
        error = "interrupted"
        raise
    except BaseException as exc:  # a sink or our own code failed: the run did not succeed
        error = _describe(exc)
        raise
    finally:
        wall = time.perf_counter() - wall
        if bar is not None:
            bar.close()
        late: BaseException | None = None  # a sink's failure on the last rows or at close
        try:
            master.flush()
        except BaseException as exc:  # noqa: BLE001 - raised below, after the summary
            late = exc
        for sink in opened:
            try:
                sink.close(error if late is None else _describe(late))
            except BaseException as exc:  # noqa: BLE001 - raised below, after the summary
                late = late or exc
        if late is not None and error is None:
            error = _describe(late)
        else:
            late = None  # the run's own error goes up
        summary = sim.summary() if master.ticks_done else {}
        if error is not None:  # plausibility is about runs that finish; this one failed
            summary["warnings"] = []
        stop = master.terminated
        status = "error" if error is not None else "terminated" if stop else "ok"
        if stop is not None:
            summary.update(terminated_by=stop.unit, terminated_at_s=stop.last_time,
                           terminated=str(stop))
        if info.strings:  # the String outputs' last values (no min or max)
            summary["strings"] = {f"{u}.{n}": v for (u, n), v in
                                  zip(info.strings, master.strings, strict=True)}
        summary.update(status=status, error=error,
                       wall_time_s=wall, steps=master.tick, step_s=sc.step,
                       scenario=str(sc.path) if sc.path else None,
                       parameters=sim.parameters,
                       calibrated_J0=(sim.calibrated_J0.reshape(-1).tolist()
                                      if sim.calibrated_J0 is not None else None),
                       unit_timing=unit_timing(sim.units, before, wall),
                       setup_s=dict(sim.setup_times), executor=master.executor.name,
                       executor_reason=master.executor_reason, writer=writer)
        if folder is not None:
            try:
                (folder / "summary.json").write_text(json.dumps(json_safe(summary), indent=2))
            except OSError as exc:  # a full disk: the run's own error, if any, goes up
                exc.filename = exc.filename or str(folder / "summary.json")
                (folder / "summary.json").unlink(missing_ok=True)  # not half a summary
                if error is None and late is None:
                    raise
    if late is not None:
        raise late
    return RunResult(summary, folder, error)


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def unit_timing(units, before: dict[str, dict[str, float]], wall: float) -> dict[str, Any]:
    """Per unit, the wall time (s) of the run spent in doStep, get and set (measured at the
    FMI choke point, or around the in-process calls) and their share of the run's wall
    time; ``master`` is the rest (the master loop, the sinks)."""
    out: dict[str, Any] = {}
    for u in units:
        t = {k: v - before.get(u.name, {}).get(k, 0.0) for k, v in u.timing().items()}
        total = sum(t.values())
        out[u.name] = {**{f"{k}_s": v for k, v in t.items()}, "total_s": total,
                       "share": total / wall if wall > 0 else None}
    rest = wall - sum(v["total_s"] for v in out.values())
    out["master"] = {"total_s": rest, "share": rest / wall if wall > 0 else None}
    return out


class _Progress:
    """An observer: the progress bar advances by each recorded block."""

    def __init__(self, bar):
        self.bar = bar

    def write(self, first_tick: int, block) -> None:
        self.bar.update(len(block))


def _on_block(pending: list[int]):
    """After each block of ticks: act on deferred signals."""

    def on_block(tick: int) -> None:
        if pending:
            raise Interrupted(pending[0])

    return on_block
