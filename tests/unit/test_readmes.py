"""The component READMEs' port tables are the ones generated from the port declarations."""

from __future__ import annotations

import re

import pytest

from components import REGISTRY
from components.contract import Component, Kind, inp, out, param
from components.port_table import END, START, _readmes, port_table_markdown, render

READMES = _readmes()


def test_every_registered_component_has_a_readme():
    assert sorted(c.__name__ for c in READMES.values()) == sorted(
        c.__name__ for c in REGISTRY.values())
    for path, cls in READMES.items():
        assert path.is_file(), f"{cls.__name__}: no {path}"
        assert path.parent.name == cls.__module__.split(".")[1]


@pytest.mark.parametrize("path", list(READMES), ids=lambda p: p.parent.name)
def test_readme_table_is_current(path):
    text = path.read_text()
    assert text.count(START) == 1 and text.count(END) == 1
    between = text.split(START, 1)[1].split(END, 1)[0]
    assert between == "\n" + port_table_markdown(READMES[path]), (
        f"{path} is stale: run `python -m components.port_table`")


@pytest.mark.parametrize("path", list(READMES), ids=lambda p: p.parent.name)
def test_readme_table_lists_every_port(path):
    cls = READMES[path]
    table = port_table_markdown(cls)
    names = re.findall(r"^\| `([^`]+)` \|", table, re.M)
    assert names == [p.name for p in cls.ports]


@pytest.mark.parametrize("path", list(READMES), ids=lambda p: p.parent.name)
def test_readme_cites_equations(path):
    assert re.search(r"Eqs?\. \d", path.read_text())


class _Toy(Component):
    ports = (
        inp("u", "m/s", 0.5, "an input", size=2),
        out("y", ("m", "rad"), "an output | with a bar", size=2, depends_on=("u",)),
        out("z", "1", "state only"),
        param("k", "1/s", 2.0, "a gain"),
        param("mode", "1", "a", "a mode", choices=("a", "b")),
    )


def test_port_table_rows():
    table = port_table_markdown(_Toy)
    lines = table.strip().splitlines()
    assert len(lines) == 2 + len(_Toy.ports)
    assert lines[2] == "| `u` | input | 2 | m/s | 0.5 (all) | an input |  |"
    assert lines[3] == "| `y` | output | 2 | m, rad |  | an output \\| with a bar | u |"
    assert lines[4] == "| `z` | output | 1 | 1 |  | state only | none |"
    assert lines[5] == "| `k` | parameter | 1 | 1/s | 2 | a gain |  |"
    assert "`a`, `b`" in lines[6] and lines[6].startswith("| `mode` | parameter")
    assert all(p.kind in (Kind.INPUT, Kind.OUTPUT, Kind.PARAMETER) for p in _Toy.ports)


def test_render_replaces_only_the_block():
    text = f"head\n{START}\nold table\n{END}\ntail\n"
    new = render(text, _Toy)
    assert new.startswith("head\n") and new.endswith("tail\n") and "old table" not in new
    assert render(new, _Toy) == new
    with pytest.raises(ValueError):
        render("no markers", _Toy)
