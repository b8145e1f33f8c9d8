"""modelDescription-only FMU archives for the scenario checks (they never get loaded)."""

from __future__ import annotations

import zipfile
from pathlib import Path

_HEAD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="{name}" guid="{{fake-{name}}}"
  numberOfEventIndicators="0">
{kind}
<ModelVariables>
{variables}
</ModelVariables>
<ModelStructure>
<Outputs>
{outputs}
</Outputs>
<InitialUnknowns>
{outputs}
</InitialUnknowns>
</ModelStructure>
</fmiModelDescription>
"""
COSIM = ('<CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true" '
         'canGetAndSetFMUstate="{state}"/>')
ME = '<ModelExchange modelIdentifier="{name}"/>'


def write_fake_fmu(path: Path, name: str, variables: list[dict], *, version: str = "2.0",
                   cosim: bool = True, can_get_state: bool = True, binary: bool = True) -> Path:
    """``variables``: dicts with name, causality, type (Real/Integer/...), unit, start, deps
    (list of 1-based indices of inputs an output depends on; None = attribute absent),
    variability (default: fixed for parameters, else continuous or discrete by type; None =
    attribute absent).
    ``binary``: an empty placeholder for this platform's shared library, which the checks
    require to exist (it is never loaded)."""
    rows, outs = [], []
    for i, v in enumerate(variables, start=1):
        typ = v.get("type", "Real")
        attrs = ""
        if v.get("start") is not None:
            attrs += f' start="{v["start"]}"'
        if v.get("unit") and typ == "Real":
            attrs += f' unit="{v["unit"]}"'
        variability = "fixed" if v["causality"] == "parameter" else "continuous"
        if typ != "Real":
            variability = "fixed" if v["causality"] == "parameter" else "discrete"
        variability = v.get("variability", variability)
        var_attr = "" if variability is None else f' variability="{variability}"'
        initial = ' initial="calculated"' if v["causality"] == "output" else ""
        rows.append(f'<ScalarVariable name="{v["name"]}" valueReference="{i}" '
                    f'causality="{v["causality"]}"{var_attr}{initial}>'
                    f'<{typ}{attrs}/></ScalarVariable>')
        if v["causality"] == "output":
            deps = v.get("deps", [])
            dep_attr = "" if deps is None else f' dependencies="{" ".join(map(str, deps))}"'
            outs.append(f'<Unknown index="{i}"{dep_attr}/>')
    kind = (COSIM if cosim else ME).format(name=name, state=str(can_get_state).lower())
    text = _HEAD.format(version=version, name=name, kind=kind, variables="\n".join(rows),
                        outputs="\n".join(outs))
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", text)
        if binary:
            import fmpy

            # an ELF header only (the checks read no further): not loadable
            z.writestr(f"binaries/{fmpy.platform}/{name}{fmpy.sharedLibraryExtension}",
                       b"\x7fELF\x02\x01\x01" + bytes(57))
    return path


def vector(name: str, n: int, causality: str, unit: str = "", start=0.0, **kw) -> list[dict]:
    return [dict(name=f"{name}[{i}]", causality=causality, unit=unit, start=start, **kw)
            for i in range(1, n + 1)]
