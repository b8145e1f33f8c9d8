"""Loading a scenario file: find it, build our FMUs it names, then check it."""

from __future__ import annotations

import os
import stat
import sys
import tomllib
from pathlib import Path
from typing import Any

from orchestrator.cosim.scenario.checks import check_scenario
from orchestrator.cosim.scenario.model import (
    DEFAULT_SCENARIO,
    FMU_DIR,
    SCENARIO_DIR,
    Scenario,
    ScenarioError,
    our_fmu,
)


def load_scenario(source: str | Path | None = None, overrides: dict[str, Any] | None = None,
                  stop_time: float | None = None, inprocess: bool = False,
                  build: bool = True, step: float | None = None,
                  built: set[Path] | None = None) -> Scenario:
    """Read and check a scenario file, TOML or an SSP archive (``.ssp``, see
    :mod:`orchestrator.cosim.scenario.ssp`); default: the bundled paper circle.

    ``overrides`` maps ``component.parameter`` to values (as with ``--set``);
    ``stop_time`` and ``step`` (s) replace the file's [simulation] values;
    ``inprocess`` steps our own models in-process instead of through their FMUs (the speed
    baseline); ``build`` first (re)builds our FMUs under ``fmus/`` that the file names,
    when missing or stale (:func:`build_fmus`), then checks; ``built``: see there.
    """
    path = Path(source) if source is not None else DEFAULT_SCENARIO
    if not path.exists() and (SCENARIO_DIR / path).exists():
        path = SCENARIO_DIR / path
    if not path.exists() and (SCENARIO_DIR / f"{path}.toml").exists():
        path = SCENARIO_DIR / f"{path}.toml"
    if not path.exists():
        raise ScenarioError([f"scenario file not found: {source}"], str(source))
    if path.suffix == ".ssp":  # an SSP archive: its own FMUs, the same checks
        from orchestrator.cosim.scenario.ssp import ssp_to_toml

        return check_scenario(ssp_to_toml(path), path, overrides, stop_time, inprocess, step)
    text = read_text(path, "scenario")
    if build and not inprocess:
        build_fmus(text, path.parent, built)
    return check_scenario(text, path, overrides, stop_time, inprocess, step)


MAX_TEXT = 16 << 20  # bytes a scenario or spec file may have


def read_text(path: Path, what: str = "file") -> str:
    """The UTF-8 text of ``path``; ScenarioError if it is a folder, unreadable or binary."""
    if path.is_dir():
        raise ScenarioError([f"{path} is a folder, not a {what} file"], str(path))
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):  # a FIFO would block, /dev/zero never end
            raise ScenarioError([f"not a regular file: a {what} is a TOML text file"],
                                str(path))
        if st.st_size > MAX_TEXT:
            raise ScenarioError([f"{st.st_size:,} bytes, above the {MAX_TEXT:,} a {what} "
                                 "may have"], str(path))
        with open(path, "rb") as f:
            return f.read(MAX_TEXT + 1)[:MAX_TEXT].decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError([f"not a UTF-8 text file (byte {exc.start}: {exc.reason}); "
                             f"a {what} is TOML text"], str(path)) from None
    except OSError as exc:
        raise ScenarioError([f"cannot read {what}: {exc.strerror or exc}"], str(path)) from None


def build_fmus(text: str, base: Path | None = None, built: set[Path] | None = None) -> None:
    """The step before the checks: build our FMUs under ``fmus/`` that scenario ``text``
    names (paths relative to ``base``, default the working folder) when missing or stale,
    with one line on stderr per FMU built (a first run compiles them). Anything malformed
    is left to :func:`check_scenario` to report. ``built``: FMU paths already built or
    found fresh by a caller loading several scenarios at once (skipped; those handled here
    are added): each staleness check lists and stats the components package (20 ms)."""
    try:
        comps = tomllib.loads(text).get("components")
    except (tomllib.TOMLDecodeError, RecursionError):  # check_scenario reports it
        return
    if not isinstance(comps, dict):
        return
    base = base if base is not None else Path.cwd()
    fmus = [f for f in (our_fmu(spec, base) for spec in comps.values())
            if f and (built is None or f not in built)]
    if fmus:
        from components.fmu.build import ensure_built

        for folder in dict.fromkeys(f.parent for f in fmus):
            names = [f.stem for f in fmus if f.parent == folder]
            ensure_built(list(dict.fromkeys(names)), folder, log=_built_line,
                         flavour=_FLAVOURS[folder.relative_to(FMU_DIR.resolve()).as_posix()])
        if built is not None:
            built.update(fmus)


# ensure_built's flavour for each folder of ours under FMU_DIR
_FLAVOURS = {".": "auto", "fmi3": "fmi3", "python": "python"}


def _built_line(message: str) -> None:
    """Report an FMU built, not one kept (stderr: stdout carries a command's result)."""
    if ": built" in message:
        print(message, file=sys.stderr, flush=True)
