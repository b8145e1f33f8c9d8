"""Parameter ranges declared once on the ports (``components.contract.Range``): the Python
check agrees with each declared bound, the FMI min/max carry exactly the inclusive numeric
bounds, the generated C check covers every declared range, and the port tables show them.
The C messages against the Python ones, through the real FMUs, are in
``tests/integration/test_range_messages.py``."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components import REGISTRY
from components.contract import Component, Kind, Range, Type, param
from components.fmu.description import model_description
from components.fmu.native.ports_header import ports_header
from components.port_table import port_table_markdown
from tests.range_cases import cases

CLASSES = sorted(REGISTRY.values(), key=lambda c: c.fmu_name)
ALL_CASES = [c for cls in CLASSES for c in cases(cls)]
RANGED = [(cls, p) for cls in CLASSES for p in cls.ports_of(Kind.PARAMETER)
          if p.valid is not None]


def about(port: str, msgs: list[str]) -> list[str]:
    return [m for m in msgs if m.startswith(f"{port} = ")]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.fmu_name)
def test_the_start_values_are_allowed(cls):
    assert cls().check(cls.default_params()) == []


@pytest.mark.parametrize("case", [c for c in ALL_CASES if c.allowed is not None], ids=repr)
def test_check_agrees_with_the_bound(case):
    """Each value at or beside a bound is refused exactly when the bound says so, with one
    message naming the parameter."""
    cls = case.cls
    msgs = about(case.port, cls().check(cls.make_params(case.overrides)))
    assert len(msgs) == (0 if case.allowed else 1), msgs


def test_every_declared_range_has_cases():
    covered = {(c.cls, c.port) for c in ALL_CASES}
    assert {(cls, p.name) for cls, p in RANGED} <= covered


@settings(max_examples=200, deadline=None)
@given(lo=st.floats(-1e3, 1e3), width=st.floats(0, 1e3), x=st.floats(allow_nan=True),
       strict=st.booleans())
def test_random_values_against_a_range(lo, width, x, strict):
    """A random value inside or outside a random range: refused exactly when outside."""
    hi = lo + width
    r = Range(gt=lo, lt=hi) if strict else Range(ge=lo, le=hi)
    port = param("v", "m", lo, valid=r)
    inside = (lo < x < hi) if strict else (lo <= x <= hi)
    msg = port.problem(x, {})
    assert (msg is None) == inside
    if msg is not None:
        assert msg == f"v = {x!r} is out of range: allowed {lo!r} {'<' if strict else '<='} " \
                      f"v {'<' if strict else '<='} {hi!r} m"


def test_a_name_bound_reads_the_other_parameter():
    port = param("q_max", "m", 0.28, valid=Range(gt="q_min"))
    assert port.problem(0.28, {"q_min": 0.12}) is None
    assert port.problem(0.28, {"q_min": 0.3}) == \
        "q_max = 0.28 is out of range: allowed q_max > q_min (0.3) m"


def test_the_messages_word_each_kind_of_range():
    vec = param("s", ("m", "rad"), 0.0, size=2, valid=Range(ge=0, finite=True))
    assert vec.problem([1.0, math.inf], {}) == \
        "s = [1.0, inf] is out of range: allowed 0 <= s[i] < inf (m, rad)"
    odd = param("p", "1", 3, type=Type.INTEGER, valid=Range(ge=3, odd=True))
    assert odd.problem(4, {}) == "p = 4 is out of range: allowed odd integer p >= 3"
    nz = param("J", "1", 0.0, size=2, valid=Range(finite=True, nonzero=True, note="why"))
    assert nz.problem(np.zeros(2), {}) == \
        "J = [0.0, 0.0] is out of range: allowed -inf < J[i] < inf, not all zero (why)"
    ch = param("k", "1", "a", type=Type.STRING, choices=("a", "b"))
    assert ch.problem("it's", {}) == "k = \"it's\" must be one of ['a', 'b']"


def test_a_range_refuses_two_lower_or_two_upper_bounds():
    with pytest.raises(ValueError, match="gt or ge"):
        Range(gt=0, ge=0)
    with pytest.raises(ValueError, match="lt or le"):
        Range(lt=0, le=0)


@pytest.mark.parametrize("cls, port", RANGED, ids=lambda x: getattr(x, "name", None) or
                         getattr(x, "fmu_name", ""))
def test_fmi_min_max_are_the_inclusive_numeric_bounds(cls, port):
    r = port.valid
    assert port.fmi_min == (None if r.ge is None or isinstance(r.ge, str) else r.ge)
    assert port.fmi_max == (None if r.le is None or isinstance(r.le, str) else r.le)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.fmu_name)
def test_the_model_description_carries_min_max_and_the_start_lies_within(cls):
    root = model_description(cls, "{x}", cls.fmu_name, {})
    by_name = {sv.get("name"): sv[0] for sv in root.iter("ScalarVariable")}
    for port in cls.ports:
        for name in port.flat_names():
            el = by_name[name]
            lo, hi = el.get("min"), el.get("max")
            assert (lo is None) == (port.fmi_min is None), name
            assert (hi is None) == (port.fmi_max is None), name
            if lo is not None:
                assert float(lo) == port.fmi_min and float(el.get("start")) >= float(lo)
            if hi is not None:
                assert float(hi) == port.fmi_max and float(el.get("start")) <= float(hi)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.fmu_name)
def test_the_c_check_has_one_block_per_declared_range(cls):
    """ports_check in the generated header: a message for every range and choices, and no
    model file writes a range by hand (no "is out of range" text left in the C sources)."""
    header = ports_header(cls, "{x}")
    body = header[header.index("static inline int ports_check"):]
    for p in cls.ports_of(Kind.PARAMETER):
        if p.valid is not None:
            assert f'"{p.name} = %s is out of range: allowed ' in body, p.name
        if p.choices:
            assert f'"{p.name} = " "%s" " must be one of ' in body, p.name
    assert "parameters_check" in header


def test_no_range_is_written_by_hand_in_c():
    from pathlib import Path
    root = Path(__file__).resolve().parents[2] / "components"
    sources = [*root.rglob("*.c"), *root.rglob("*.h")]
    assert sources
    hand = [f"{f.name}: {m}" for f in sources
            for m in re.findall(r".*(?:is out of range|must be one of).*", f.read_text())
            if not f.name == "py_check.h"]
    assert hand == []


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.fmu_name)
def test_the_port_table_shows_each_range(cls):
    table = port_table_markdown(cls)
    for p in cls.ports_of(Kind.PARAMETER):
        row = next(r for r in table.splitlines() if r.startswith(f"| `{p.name}` |"))
        assert (p.valid is not None) == ("allowed: `" in row), p.name
        if p.valid is not None:
            assert f"allowed: `{p.valid.text(p)}`" in row.replace("\\|", "|"), p.name


@pytest.mark.parametrize("bad", [
    param("x", "m", 1.0, valid=Range(gt="v")),                       # names a vector
    param("x", "m", 1.0, valid=Range(gt="nobody")),                  # names no port
    param("x", "1", 1.0, valid=Range(ge=1, odd=True)),               # odd on a Real
    param("x", "1", "a", type=Type.STRING, valid=Range(ge=0)),       # a range on a String
])
def test_the_c_generator_refuses_a_range_it_cannot_check(bad):
    class Toy(Component):
        fmu_name = "Toy"
        ports = (param("v", "m", 1.0, size=2), bad)

    with pytest.raises((ValueError, KeyError)):
        ports_header(Toy, "{x}")
