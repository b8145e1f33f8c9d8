"""Which FMUs are ours (``checks.our_model``): the class's variable signature is computed
once a process, and an FMU whose variables differ is still not taken for ours."""

from __future__ import annotations

from dataclasses import replace

from components import REGISTRY
from orchestrator.cosim.model_info import ModelInfo, from_component
from orchestrator.cosim.scenario.checks import _signature, our_model

OURS = "znn-cosim components.fmu.native"


def _as_fmu(cls, **changes) -> ModelInfo:
    """Our class's model info as if read from an FMU our build wrote."""
    return replace(from_component(cls), **{"source": "fmus/x.fmu", "generation_tool": OURS,
                                            **changes})


def test_the_cached_signature_equals_a_fresh_one():
    for cls in REGISTRY.values():
        fresh = {n: (v.causality, v.type) for n, v in from_component(cls).variables.items()}
        assert _signature(cls) == fresh
        assert _signature(cls) is _signature(cls)  # computed once


def test_an_fmu_with_other_variables_is_not_ours_after_the_signature_is_cached():
    cls = REGISTRY["ZnnController"]
    assert our_model(_as_fmu(cls)) is cls  # caches the signature
    variables = dict(from_component(cls).variables)
    name = next(iter(variables))
    variables[name] = replace(variables[name], type="Integer")
    assert our_model(_as_fmu(cls, variables=variables)) is None
    variables.pop(name)
    assert our_model(_as_fmu(cls, variables=variables)) is None
    assert our_model(_as_fmu(cls, generation_tool="someone else")) is None
    assert our_model(_as_fmu(cls)) is cls
