"""Property: whatever TOML document or ``--set`` value a user gives, the scenario checks
return a valid scenario or raise ScenarioError, never anything else."""

from __future__ import annotations

import json
import math
import os
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.cosim.scenario import (
    DEFAULT_SCENARIO,
    FMU_DIR,
    Scenario,
    ScenarioError,
    check_scenario,
    parse_value,
)
from orchestrator.cosim.scenario.checks import MAX_STEPS

pytestmark = pytest.mark.usefixtures("project_fmus")  # check_scenario builds nothing

# modest by default (a few seconds); ZNN_FUZZ_EXAMPLES=2000 searches deeper
FUZZ = settings(max_examples=int(os.environ.get("ZNN_FUZZ_EXAMPLES", "60")), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
BASE_TEXT = DEFAULT_SCENARIO.read_text().replace('"../fmus/', f'"{FMU_DIR}/')
BASE = tomllib.loads(BASE_TEXT)

keys = st.one_of(st.sampled_from(["start", "stop", "step", "fmu", "component", "parameters",
                                  "gamma", "q0", "q_min", "to", "delayed", "every", "plant",
                                  "controller", "delta", "enabled", "plant.Pa", "J0[3]"]),
                 st.text(st.characters(codec="utf-8", exclude_categories=["Cs"]),
                         max_size=8))
scalars = st.one_of(st.booleans(), st.integers(-10**20, 10**20),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, 1e-300, 1e300, -1.0, 0.001, 20.0]),
                    st.text(max_size=12),
                    st.sampled_from(["laf", "psaf", "circle", "plant.Pa", "controller.qdot",
                                     str(FMU_DIR / "Path.fmu"), "../fmus/Path.fmu",
                                     "ZnnController", "CabinRobot"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=6), st.dictionaries(keys, inner, max_size=4)), max_leaves=12)


def toml_value(v) -> str:
    """``v`` as a TOML inline value (our own writer: tomllib only reads)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)  # inf, -inf, 1e+300 are TOML too
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {toml_value(x)}"
                           for k, x in v.items()) + "}"


def toml_doc(doc: dict) -> str:
    return "\n".join(f"{json.dumps(k, ensure_ascii=False)} = {toml_value(v)}"
                     for k, v in doc.items()) + "\n"


def paths(d, prefix=()):
    for k, v in d.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from paths(v, (*prefix, k))


ALL_PATHS = list(paths(BASE))


@st.composite
def mutated(draw):
    """The paper circle with a few keys replaced, deleted or added."""
    doc = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(ALL_PATHS))
        parent = doc
        for k in path[:-1]:
            parent = parent.get(k) if isinstance(parent, dict) else None
        if not isinstance(parent, dict):
            continue
        op = draw(st.sampled_from(["replace", "delete", "add"]))
        if op == "delete":
            parent.pop(path[-1], None)
        elif op == "replace":
            parent[path[-1]] = draw(values)
        else:
            parent[draw(keys)] = draw(values)
    return doc


def assert_checked(text: str, **kw) -> None:
    try:
        sc = check_scenario(text, DEFAULT_SCENARIO, **kw)
    except ScenarioError as exc:
        assert exc.problems and all(isinstance(p, str) and p for p in exc.problems)
        return
    assert isinstance(sc, Scenario)
    assert math.isfinite(sc.start) and sc.step > 0 and sc.stop > sc.start
    assert 1 <= sc.n_steps <= MAX_STEPS and sc.components


def test_the_fuzz_writer_round_trips_the_paper_circle():
    assert tomllib.loads(toml_doc(BASE)) == BASE
    assert isinstance(check_scenario(toml_doc(BASE), DEFAULT_SCENARIO), Scenario)


@FUZZ
@given(mutated())
def test_mutated_scenarios_are_valid_or_a_scenario_error(doc):
    assert_checked(toml_doc(doc))


@FUZZ
@given(st.dictionaries(keys, values, max_size=6))
def test_arbitrary_documents_are_valid_or_a_scenario_error(doc):
    assert_checked(toml_doc(doc))


@FUZZ
@given(st.text(max_size=200))
def test_arbitrary_text_is_valid_or_a_scenario_error(text):
    assert_checked(text)


refs = st.one_of(
    st.sampled_from(["controller.gamma", "controller.activation", "controller.p",
                     "controller.J0[3]", "controller.J0", "plant.q0", "plant.q0[2]",
                     "plant.q_min", "plant.Pa", "path.shape", "noise.kind", "plant.q0[9]",
                     "nothing.x", "controller", ".gamma", "controller."]),
    st.text(max_size=20))


@FUZZ
@given(st.dictionaries(refs, st.one_of(st.text(max_size=30), values.map(toml_value)),
                       max_size=4),
       st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)))
def test_set_values_and_stop_times_are_valid_or_a_scenario_error(sets, stop):
    overrides = {k: parse_value(v) for k, v in sets.items()}  # never raises
    assert_checked(BASE_TEXT, overrides=overrides, stop_time=stop)
