"""Fuzz of the FMU and SSP loaders: random zip members (names, links, sizes) and random
XML never give anything but the loaders' own errors, which the CLI turns into exit 2 with
a message (tests/e2e/test_hardening_s2.py runs the CLI on the named cases)."""

from __future__ import annotations

import itertools
import os
import stat
import tempfile
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.cosim.model_info import ModelInfoError, from_fmu
from orchestrator.cosim.scenario import ScenarioError
from orchestrator.cosim.scenario.ssp import ssp_to_toml

_N = itertools.count()
parts = st.sampled_from(["a", "..", ".", "", "resources", "binaries", "linux64", "x.so",
                         "modelDescription.xml", "SystemStructure.ssd", "C:", "\\", "é"])
names = st.one_of(st.lists(parts, min_size=1, max_size=4).map("/".join),
                  st.text(max_size=12))
attr = st.text(alphabet="ab<>&\"'=1. -", max_size=10)
xml = st.one_of(
    st.binary(max_size=200),
    st.builds(lambda v, n, a: (
        f'<?xml version="1.0"?><fmiModelDescription fmiVersion="{v}" modelName="{n}" '
        f'guid="g"><CoSimulation modelIdentifier="{n}"/><ModelVariables>'
        f'<ScalarVariable name="{a}" valueReference="0" causality="output"><Real/>'
        f'</ScalarVariable></ModelVariables><ModelStructure/></fmiModelDescription>').encode(),
        st.sampled_from(["2.0", "3.0", "1.0", "", "x"]), st.sampled_from(["M", "", "a b"]),
        attr),
    st.builds(lambda e, s: (
        f'<?xml version="1.0"?><ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard'
        f'.org/SSP1/SystemStructureDescription" version="1.0" name="s"><ssd:System name="s">'
        f'<ssd:Elements><ssd:Component name="{e}" source="{s}"/></ssd:Elements></ssd:System>'
        f'</ssd:SystemStructureDescription>').encode(), attr, names))
members = st.lists(st.tuples(names, st.binary(max_size=64), st.sampled_from(
    [0, stat.S_IFLNK | 0o777, stat.S_IFIFO | 0o644, stat.S_IFREG | 0o644])), max_size=5)


def write(folder: Path, suffix: str, extra, description: bytes | None, main: str) -> Path:
    path = folder / f"a{next(_N)}{suffix}"
    with zipfile.ZipFile(path, "w") as z:
        if description is not None:
            z.writestr(main, description)
        for name, data, mode in extra:
            info = zipfile.ZipInfo(name or "x")
            info.create_system, info.external_attr = 3, mode << 16
            try:
                z.writestr(info, data)
            except (ValueError, UnicodeError):
                pass
    return path


@pytest.mark.filterwarnings("ignore:Duplicate name")
@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(extra=members, description=st.one_of(st.none(), xml))
def test_the_loaders_raise_only_their_own_errors(extra, description):
    with tempfile.TemporaryDirectory(prefix="znn-fuzz-") as tmp:
        folder = Path(tmp)
        old = os.environ.get("XDG_CACHE_HOME")
        os.environ["XDG_CACHE_HOME"] = str(folder / "cache")
        try:
            fmu = write(folder, ".fmu", extra, description, "modelDescription.xml")
            try:
                from_fmu(fmu)
            except ModelInfoError as exc:
                assert str(exc)
            ssp = write(folder, ".ssp", extra, description, "SystemStructure.ssd")
            try:
                ssp_to_toml(ssp)
            except ScenarioError as exc:
                assert str(exc)
        finally:
            if old is None:
                os.environ.pop("XDG_CACHE_HOME")
            else:
                os.environ["XDG_CACHE_HOME"] = old
            for dirpath, _, _ in os.walk(folder):  # the cache is read-only
                os.chmod(dirpath, 0o700)
