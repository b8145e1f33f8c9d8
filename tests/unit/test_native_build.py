"""The native build's pure parts: header discovery, flat sources, platforms, commands, and
the modelDescription the native and pythonfmu builds share."""

from __future__ import annotations

import pytest

from components import DesiredPath, ZnnController
from components.fmu.description import model_description
from components.fmu.native import build


def test_headers_found_recursively_and_flattened(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "shared.h").write_text('#include "inner.h"\n')
    (tmp_path / "b" / "inner.h").write_text("#include <math.h>\n")
    model = tmp_path / "a" / "M.c"
    model.write_text('#include "model.h"\n#include "M_ports.h"\n  # include "../b/shared.h"\n')
    found = build._local_headers([model], {"M_ports.h"})
    assert set(found) == {"model.h", "shared.h", "inner.h"}
    assert found["inner.h"] == (tmp_path / "b" / "inner.h").resolve()
    assert found["model.h"] == build.NATIVE_DIR / "model.h"
    build._flat_copy(model, tmp_path / "flat.c")
    text = (tmp_path / "flat.c").read_text()
    assert '# include "shared.h"' in text and "../b" not in text


def test_missing_header_is_a_build_error(tmp_path):
    model = tmp_path / "M.c"
    model.write_text('#include "nowhere.h"\n')
    with pytest.raises(build.BuildError, match="nowhere.h"):
        build._local_headers([model], set())


def test_platforms_are_checked():
    assert build.parse_platforms("win64, linux64,win64") == ["win64", "linux64"]
    assert build.parse_platforms(None) == [build.host_platform()]
    with pytest.raises(build.BuildError, match="solaris"):
        build.parse_platforms("linux64,solaris")


def test_compile_command_links_libm_and_hides_symbols(tmp_path):
    cmd = build.compile_command(["cc"], "Path", "linux64", tmp_path / "Path.so")
    assert cmd[-1] == "-lm" and "-fvisibility=hidden" in cmd and "-shared" in cmd
    assert cmd.index("Path.c") < cmd.index("-lm")
    win = build.compile_command(["zig", "cc"], "Path", "win64", tmp_path / "Path.dll")
    assert "-fPIC" not in win and "-lm" not in win


def test_native_description_and_units():
    root = model_description(ZnnController, "{g}", "ZnnController", {},
                             needs_execution_tool=False, source_files=("a.c", "b.c"))
    cs = root.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    assert [f.get("name") for f in cs.find("SourceFiles")] == ["a.c", "b.c"]
    assert root.find("DefaultExperiment").attrib == {"startTime": "0", "stopTime": "20",
                                                     "stepSize": "0.001"}
    units = {sv.get("name"): sv[0].get("unit") for sv in root.find("ModelVariables")}
    # row-major 5x6: rows 1-3 (elements 1-18) m/m, rows 4-5 (19-30) rad/m
    for prefix in ("J0", "J"):
        assert [units[f"{prefix}[{i}]"] for i in (1, 18, 19, 30)] == ["1", "1", "rad/m",
                                                                     "rad/m"]
    names = [u.get("name") for u in root.find("UnitDefinitions")]
    assert "rad/m" in names


def test_source_hash_changes_with_the_model_file(monkeypatch, tmp_path):
    before = build.source_hash(DesiredPath, ["linux64"])
    assert before == build.source_hash(DesiredPath, ["linux64"])
    assert before != build.source_hash(DesiredPath, ["linux64", "win64"])
    copy = tmp_path / "Path.c"
    copy.write_text(build.model_source(DesiredPath).read_text() + "\n/* changed */\n")
    monkeypatch.setattr(build, "model_source", lambda cls: copy)
    assert build.source_hash(DesiredPath, ["linux64"]) != before


def test_the_package_is_listed_once_per_batch_and_anew_for_the_next(monkeypatch, tmp_path):
    """ensure_built lists the components package once for all the models it checks; the
    next batch (or a call outside one) sees a file added since."""
    package = tmp_path / "components"
    native = package / "fmu" / "native"
    native.mkdir(parents=True)
    (package / "a.py").write_text("")
    monkeypatch.setattr(build, "NATIVE_DIR", native)
    added = package / "b.h"
    with build.one_batch():
        first = build._package_files()
        added.write_text("")
        assert build._package_files() == first == [package / "a.py"]
    with build.one_batch():
        assert added in build._package_files()
    assert build._package_files() == [package / "a.py", added]


def test_a_c_files_includes_are_read_once_while_it_is_unchanged(tmp_path, monkeypatch):
    """The FMI slave and the shared headers serve every model: read once a process, and
    again once the file changes (size or mtime)."""
    import os

    c = tmp_path / "m.c"
    c.write_text('#include "a.h"\n')
    reads = []
    real = type(c).read_text
    monkeypatch.setattr(type(c), "read_text", lambda self, *a: reads.append(self) or real(self))
    assert build._includes(c) == ["a.h"] and build._includes(c) == ["a.h"]
    assert reads == [c]
    c.write_text('#include "a.h"\n#include "bb.h"\n')
    os.utime(c, ns=(1, 1))
    assert build._includes(c) == ["a.h", "bb.h"] and len(reads) == 2


def test_the_package_stamp_is_taken_once_per_batch_and_changes_with_a_file(monkeypatch,
                                                                          tmp_path):
    package = tmp_path / "components"
    native = package / "fmu" / "native"
    native.mkdir(parents=True)
    a = package / "a.py"
    a.write_text("x = 1\n")
    monkeypatch.setattr(build, "NATIVE_DIR", native)
    with build.one_batch():
        first = build._package_stamp()
        a.write_text("x = 22\n")  # within the batch: the stamp taken stands
        assert build._package_stamp() == first
    assert build._package_stamp() != first  # the next check sees the change
