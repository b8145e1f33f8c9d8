"""``znn-cosim``: run, validate and inspect co-simulation scenarios.

Exit status: 0 success, 1 the run failed (an FMU error or non-finite output), 2 invalid
input (scenario, FMU or option), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
import warnings
from pathlib import Path

# nothing heavy at import time: a Ctrl-C while numpy and the FMU libraries load must reach
# main()'s handler (see main); console, signals and sizes import only the standard library
from orchestrator.run import signals  # noqa: E402
from orchestrator.run.console import print_summary, print_timing  # noqa: E402
from orchestrator.run.sizes import check_sizes  # noqa: E402

EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED, EXIT_TERMINATED = 1, 2, 130, 143


def cmd_run(args) -> int:
    writer = None
    if not (args.no_rerun and args.no_mcap):  # its imports overlap the set-up below
        from orchestrator.run.sink_launch import prestart  # imports no numpy: forks at once

        writer = prestart(rerun=not args.no_rerun, mcap=not args.no_mcap)
    try:
        return _run(args, writer)
    finally:
        if writer is not None:
            writer.cancel()  # it got no run (an input error, or a scenario that logs nothing)


def _run(args, writer) -> int:
    from orchestrator.cosim.scenario import ScenarioError, load_scenario, parse_overrides
    from orchestrator.cosim.units import UnitError
    from orchestrator.run.runner import (
        FmuLog,
        Interrupted,
        deferred_signals,
        execute,
        run_folder,
    )
    from orchestrator.run.session import Simulation

    signals.raise_noted()  # one that came during those imports
    t0 = time.perf_counter()
    scenario = load_scenario(args.scenario, parse_overrides(args.set), args.stop_time,
                             inprocess=args.inprocess)
    scenario_s = time.perf_counter() - t0
    logging = scenario.logging
    rerun = logging["rerun"] and not args.no_rerun
    mcap = logging["mcap"] and not args.no_mcap
    every = logging["every"] if args.every is None else args.every
    if every < 1:
        raise ScenarioError([f"--every {every}: must be an integer >= 1"], "--every")

    from orchestrator.run.recover import is_unfinished, unfinished_note

    out = Path(args.out) if args.out else None
    try:
        claim = run_folder(scenario.path, out, args.overwrite)
    except ScenarioError as exc:
        # a killed run's folder (not one in use): say how to complete its files
        if out is not None and is_unfinished(out) and not any("in use" in p
                                                                for p in exc.problems):
            raise ScenarioError([unfinished_note(out) + ", or choose another --out "
                                 "(--overwrite replaces it)"], "--out") from exc
        raise
    folder = claim.path
    started = False
    fmu_log = None
    try:
        fmu_log = FmuLog(folder)
        # signals wait for the end of a step: raised inside an FMU (setup included) they
        # would fail it
        with deferred_signals() as pending:
            try:
                sim = Simulation(scenario, log_sink=fmu_log, scenario_s=scenario_s)
            except UnitError as exc:
                started = True  # keep fmu.log: it holds the FMU's messages
                print(f"error: setting up the run failed: {exc} (FMU messages: "
                      f"{folder / 'fmu.log'})", file=sys.stderr)
                return EXIT_FAILED
            try:
                if pending:  # during setup: nothing to keep
                    raise Interrupted(pending[0])
                started = True
                result = execute(sim, folder, rerun, mcap, every, progress=not args.quiet,
                                 made_in_child=True, prestarted=writer)
            except Interrupted as exc:
                terminated = exc.signum == signal.SIGTERM
                word = "terminated" if terminated else "interrupted"
                print(f"{word}: logs kept in {folder}" if started else word, file=sys.stderr)
                return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
            finally:
                sim.close()
    finally:
        if fmu_log is not None:
            fmu_log.close()
        claim.release(discard=not started)
    print(f"run folder: {folder}")
    print_summary(result.summary)
    if not result.ok:
        print(f"error: {result.error}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def cmd_validate(args) -> int:
    from orchestrator.cosim.scenario import load_scenario, parse_overrides

    scenario = load_scenario(args.scenario, parse_overrides(args.set))
    ports = {(c.source, scenario.components[c.source].info.variables[c.output].port, c.target)
             for c in scenario.connections}
    lines, problems = check_sizes(scenario)
    verdict = "valid" if not problems else "checks pass, but the run does not fit"
    print(f"{scenario.path}: {verdict} ({len(scenario.components)} components, {len(ports)} "
          f"connections of {len(scenario.connections)} values, {scenario.n_steps} steps)")
    for w in scenario.warnings:
        print(f"  note: {w}")
    print("\n".join(lines))
    for p in problems:
        print(f"error: {p}", file=sys.stderr)
    return EXIT_INVALID if problems else 0


def cmd_info(args) -> int:
    from orchestrator.cosim.scenario import ScenarioError, load_scenario
    from orchestrator.run import info

    target = Path(args.target)
    if target.suffix == ".fmu":
        print(info.describe_fmu(target))
    elif (target / "summary.json").is_file():  # a run folder
        summary = info.read_summary(target)
        print(info.describe_run(target, summary))
        try:
            print_timing(summary.get("unit_timing"))
        except (TypeError, ValueError, AttributeError, KeyError) as exc:
            raise ScenarioError([f"unit_timing has an unexpected value ({exc})"],
                                str(target / "summary.json")) from None
    else:
        print(info.describe_scenario(load_scenario(target)))
    return 0


def cmd_build(args) -> int:
    from components.fmu.build import build_all
    from components.fmu.native.build import BuildError, parse_platforms
    from orchestrator.cosim.scenario import FMU_DIR

    try:
        platforms = parse_platforms(args.platform)
        build_all(args.out or FMU_DIR, force=args.force, platforms=platforms,
                  python=not args.no_python, log=print)  # one line per FMU
    except BuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_replay(args) -> int:
    from orchestrator.run.recover import is_unfinished, unfinished_note
    from orchestrator.run.replay import replay

    folder = Path(args.run_dir)
    if is_unfinished(folder if folder.suffix != ".rrd" else folder.parent):
        print(f"note: {unfinished_note(folder)}", file=sys.stderr)
    return replay(folder)


def cmd_recover(args) -> int:
    from orchestrator.run.recover import RecoverRefused, recover

    folder = Path(args.run_dir)
    if not (folder / "run.mcap").exists() and not (folder / "run.rrd").exists():
        print(f"recover: no run.mcap or run.rrd in {folder}", file=sys.stderr)
        return EXIT_INVALID
    try:
        lines = recover(folder)
    except RecoverRefused as exc:
        print(f"error: recover: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except (OSError, RuntimeError) as exc:
        print(f"recover: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print("\n".join(lines))
    return 0


CORE = ("run", "validate", "info", "build", "replay", "recover")  # defined in this module


def _command(argv: list[str] | None) -> str | None:
    """The command word of ``argv`` (the first word that is not an option), or None."""
    words = sys.argv[1:] if argv is None else argv
    return next((w for w in words if not w.startswith("-")), None)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; for one of the ``CORE`` commands, without the studies' commands, so a
    run imports none of their modules."""
    parser = argparse.ArgumentParser(
        prog="znn-cosim",
        description="FMI 2.0 and 3.0 co-simulation of the ZNN model-free tracking controller "
                    "for a space in-cabin robot with a pneumatic continuum arm.",
        epilog="Exit status: 0 ok, 1 run failed, 2 invalid input, 130 Ctrl-C, 143 SIGTERM.")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of any error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="run a scenario into a run folder under logs/",
                       description="Run a scenario (default: the bundled paper circle with "
                                   "the causal ZNN, paper_circle_causal) and "
                                   "write run.rrd, run.mcap and summary.json.")
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario file or bundled name (default: paper_circle_causal; "
                        "the paper formulation: paper_circle)")
    p.add_argument("--set", action="append", metavar="COMP.PARAM=VALUE",
                   help="override a parameter (TOML value syntax; repeatable)")
    p.add_argument("--stop-time", type=float, metavar="T", help="stop time (s)")
    p.add_argument("--out", metavar="DIR", help="run folder (default: logs/<scenario>-<time>)")
    p.add_argument("--overwrite", action="store_true",
                   help="reuse a non-empty --out: replace an earlier run's files there")
    p.add_argument("--no-rerun", action="store_true", help="do not write run.rrd")
    p.add_argument("--no-mcap", action="store_true", help="do not write run.mcap")
    p.add_argument("--every", type=int, metavar="N", help="log every Nth step")
    p.add_argument("--inprocess", action="store_true",
                   help="step our models in-process instead of through their FMUs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("validate", help="check a scenario without running it",
                       description="Check a scenario and list every problem at once.")
    p.add_argument("scenario")
    p.add_argument("--set", action="append", metavar="COMP.PARAM=VALUE",
                   help="override a parameter before checking")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("info", help="an FMU's ports, a scenario's wiring, or a run folder",
                       description="Describe an FMU (ports, units, feedthrough), a scenario "
                                   "(components, connections, execution order) or a run "
                                   "folder (status, figures, wall time per unit).")
    p.add_argument("target", help="an .fmu, a scenario (.toml, .ssp) or a run folder")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("build", help="build our FMUs into fmus/",
                       description="Build CabinRobot, ZnnController, Path, Disturbance (and "
                                   "the swap-in components) as FMI 2.0 co-simulation FMUs: "
                                   "native C FMUs where a model has a C file (every "
                                   "bundled model has one), and pythonfmu FMUs for "
                                   "every model under OUT/python/.")
    p.add_argument("--out", default=None,
                   help="output folder (default: the project's fmus/, or the user cache "
                        "$XDG_CACHE_HOME/znn-cosim/fmus for an installed package)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--platform", default=None, metavar="LIST",
                   help="native binaries for these platforms, comma-separated: linux64, "
                        "win64, darwin64 (default: this machine's; others need ziglang)")
    p.add_argument("--no-python", action="store_true",
                   help="skip the pythonfmu FMUs under OUT/python/")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("replay", help="open a run's recording in the Rerun viewer",
                       description="Open RUN_DIR/run.rrd in the Rerun viewer.")
    p.add_argument("run_dir")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("recover", help="complete the files of a killed run",
                       description="Complete RUN_DIR's run.mcap (summary, indexes, footer) "
                                   "and run.rrd (footer) from what a killed run flushed, and "
                                   "write its summary.json from the logged ticks.")
    p.add_argument("run_dir")
    p.set_defaults(func=cmd_recover)

    if command in CORE:
        return parser
    # the studies register their own subcommands; imported directly so a broken module
    # fails loudly instead of its command vanishing (help and every other command)
    from orchestrator.run import export
    from orchestrator.studies import compare, paper, sweep

    for study in (export, paper, compare, sweep):
        study.add_command(sub)
    return parser


def _interrupted(exc: KeyboardInterrupt) -> int:
    terminated = getattr(exc, "signum", None) == signal.SIGTERM
    print("terminated" if terminated else "interrupted", file=sys.stderr)
    return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED


def single_threaded_blas() -> None:
    """One OpenBLAS thread unless the user chose otherwise, set before numpy loads. Its
    worker threads spin for a while after numpy loads, on the core the writer child and
    sweep workers need, and the largest matrix of a run is 5 x 6."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv: list[str] | None = None) -> int:
    """Run one command. Input problems: one message, exit 2; a failed run: exit 1; Ctrl-C:
    exit 130. No traceback reaches the user unless ``--debug`` is given. SIGTERM unwinds
    like Ctrl-C (closing files, removing temporary folders) instead of killing the process
    where it stands."""
    import threading

    single_threaded_blas()
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return _main(argv)
    previous_int = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGTERM, signals.raise_or_note)
    if previous_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, signals.raise_or_note)
    try:
        code = _main(argv)
        if signals.NOTED:  # arrived inside a finalizer or import, no check took it: act now
            return _interrupted(signals.as_exception(signals.NOTED[0]))
        return code
    finally:
        signals.NOTED.clear()
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, previous_int)


def _main(argv: list[str] | None) -> int:
    try:
        from components.fmu.native.build import MissingDependency
        from orchestrator.cosim.model_info import ModelInfoError
        from orchestrator.cosim.scenario import ScenarioError

        parser = build_parser(_command(argv))
        args = parser.parse_args(argv)
        signals.raise_noted()  # a signal that came while numpy and the rest were imported
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    if not args.debug:  # numpy's overflow chatter: a failed run says what went wrong
        warnings.filterwarnings("ignore", category=RuntimeWarning)
    try:
        return args.func(args)
    except (ScenarioError, ModelInfoError, MissingDependency) as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt as exc:  # outside the run loop (imports, checks, builds)
        if args.debug:
            raise
        return _interrupted(exc)
    except Exception as exc:  # a bug or an unforeseen failure: one line, not a traceback
        if args.debug:
            raise
        print(f"error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
              file=sys.stderr)
        return EXIT_FAILED


def entry_point() -> None:
    """The console script: ``main`` then exit without interpreter teardown.

    Every file is closed by then. Skipping teardown keeps native code that outlives its
    Python objects (pythonfmu slaves in this interpreter, rerun's threads) from crashing an
    otherwise finished run at exit, which would turn its exit status into a signal.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry_point()

