"""Our exported default archive, as it is, under other tools' SSP readers: FMPy's
``simulate_ssp`` and libcosim (``libcosimpy``, ``CosimExecution.from_ssp_file``) run it
from their own APIs and track as our master does; for OMSimulator, which cannot be
installed here, the archive has what its SSD importer reads (docs/design.md §5).

STOP: 2 s of the 20 s causal circle (FMPy's Python loop takes about 3 ms per step; the
full 20 s is measured by hand for the README). Each tool's RMSE is compared with ours over
the same time points: FMPy labels its rows 0, h, ... (its first row is the outputs after
the first step), libcosim's observer has nothing before the first step, so t = h.. T.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from orchestrator.cosim.scenario import load_scenario
from orchestrator.run.export import export_ssp
from orchestrator.run.metrics import summarize
from orchestrator.run.session import Simulation

STOP = 2.0  # s
REL = 0.01  # the "within 1 % of our RMSE"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


@pytest.fixture(scope="module")
def scenario(project_fmus):
    return load_scenario("paper_circle_causal", stop_time=STOP)


@pytest.fixture(scope="module")
def archive(scenario, tmp_path_factory):
    return export_ssp(scenario, tmp_path_factory.mktemp("tools") / "paper_circle_causal.ssp")


@pytest.fixture(scope="module")
def ours(archive):
    """Our master on the archive: time (s), Pd and Pa at every tick."""
    with Simulation.load(archive, keep_results=True) as sim:
        sim.run()
        r = sim.results()
    return {k: r[k] for k in ("time", "path.Pd", "plant.Pa")}


def rmse_mm(res: dict, ticks: np.ndarray | None = None, h: float = 1e-3) -> float:
    if ticks is not None:  # our samples at the tool's time points
        keep = np.isin(np.rint(res["time"] / h).astype(int), ticks)
        res = {k: v[keep] for k, v in res.items()}
        assert len(res["time"]) == len(ticks)
    return summarize(res)["position_rmse_mm"]


def test_fmpy_simulate_ssp_tracks_as_ours(archive, scenario, ours):
    from fmpy.ssp.simulation import simulate_ssp

    r = simulate_ssp(str(archive), stop_time=STOP, step_size=scenario.step)
    theirs = {"time": r["time"],
              "path.Pd": np.column_stack([r[f"path.Pd[{i}]"] for i in range(1, 6)]),
              "plant.Pa": np.column_stack([r[f"plant.Pa[{i}]"] for i in range(1, 6)])}
    ticks = np.rint(theirs["time"] / scenario.step).astype(int)
    ticks = ticks[ticks <= scenario.n_steps]
    theirs = {k: v[:len(ticks)] for k, v in theirs.items()}
    got, want = rmse_mm(theirs), rmse_mm(ours, ticks, scenario.step)
    print(f"position RMSE over {STOP} s: FMPy {got:.5f} mm, ours {want:.5f} mm")
    assert got == pytest.approx(want, rel=REL)


def test_libcosim_from_ssp_file_tracks_as_ours(archive, scenario, ours):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    # the step comes from the archive (its com.opensimulationplatform annotation)
    execution = CosimExecution.from_ssp_file(str(archive))
    observer = CosimObserver.create_last_value()  # kept referenced: __del__ frees it
    execution.add_observer(observer)
    index = {n: execution.slave_index_from_instance_name(n) for n in ("path", "plant")}

    def refs(unit: str, port: str) -> list[int]:
        names = {v.name.decode(): v.reference for v in execution.slave_variables(index[unit])}
        return [names[f"{port}[{i}]"] for i in range(1, 6)]

    pd, pa = refs("path", "Pd"), refs("plant", "Pa")
    rows = []
    for _ in range(scenario.n_steps):
        assert execution.step()
        rows.append(observer.last_real_values(index["path"], pd)
                    + observer.last_real_values(index["plant"], pa))
    assert execution.status().current_time == round(STOP * 1e9)  # ns
    data = np.array(rows)
    ticks = np.arange(1, scenario.n_steps + 1)
    theirs = {"time": ticks * scenario.step, "path.Pd": data[:, :5], "plant.Pa": data[:, 5:]}
    got, want = rmse_mm(theirs), rmse_mm(ours, ticks, scenario.step)
    print(f"position RMSE over {STOP} s: libcosim {got:.5f} mm, ours {want:.5f} mm")
    assert got == pytest.approx(want, rel=REL)


# --- what each reader needs, read off the archive ---------------------------------------------
def ssd_root(archive: Path):
    return etree.fromstring(zipfile.ZipFile(archive).read("SystemStructure.ssd"))


def test_no_unconnected_input_and_no_string_connectors(archive, scenario):
    """FMPy's get_connections wires an input without a connection to the source of the
    input before it; OMSimulator's Connector::NewConnector refuses a String connector."""
    connected = {(c.target, c.input) for c in scenario.connections}
    root = ssd_root(archive)
    for comp in root.iter(f"{SSD}Component"):
        for con in comp.iter(f"{SSD}Connector"):
            if con.get("kind") == "input":
                assert (comp.get("name"), con.get("name")) in connected
            assert con.find(f"{SSC}String") is None, con.get("name")


def test_string_parameters_at_their_default_are_left_out(tmp_path, scenario):
    """OMSimulator takes no ssv:String; a String that differs from the FMU's start value
    still travels (our reader, ecospy and libcosim take it)."""
    sc = load_scenario("paper_circle_causal", {"path.shape": "clover"}, stop_time=0.01)
    path = export_ssp(sc, tmp_path / "clover.ssp")
    z = zipfile.ZipFile(path)
    path_ssv = etree.fromstring(z.read("resources/path.ssv"))
    strings = {p.get("name"): p.find(f"{SSV}String").get("value")
               for p in path_ssv.iter(f"{SSV}Parameter") if p.find(f"{SSV}String") is not None}
    assert strings == {"shape": "clover"}
    controller = etree.fromstring(z.read("resources/controller.ssv"))
    assert [p.get("name") for p in controller.iter(f"{SSV}Parameter")
            if p.find(f"{SSV}String") is not None] == []    # activation = psaf, the default
    assert "resources/noise.ssv" not in z.namelist()         # kind = none, its only one
    assert load_scenario(path).components["path"].parameters["shape"] == "clover"


def test_archive_has_what_omsimulators_importer_reads(archive, scenario):
    """Checked against OMSimulator's SSD importer (src/OMSimulatorLib): Model.cpp
    (Model::importFromSnapshot, Model::getSystemType, Model::getSystemTypeHelper),
    System.cpp (System::importFromSnapshot), SystemWC.cpp
    (SystemWC::importFromSSD_SimulationInformation), ComponentFMUCS.cpp
    (ComponentFMUCS::NewComponent), Connector.cpp (Connector::NewConnector) and Values.cpp
    (Values::importStartValuesHelper). It matches elements by their prefixed names."""
    z = zipfile.ZipFile(archive)
    root = ssd_root(archive)
    assert root.get("version") == "1.0"
    # importFromSnapshot: any other child of the root is "wrong xml schema detected"
    assert {etree.QName(c).localname for c in root} <= {
        "System", "Units", "Enumerations", "DefaultExperiment"}
    system = root.find(f"{SSD}System")
    assert {etree.QName(c).localname for c in system} <= {
        "SimulationInformation", "ElementGeometry", "ParameterBindings", "Connections",
        "Connectors", "Elements", "Annotations"}
    # getSystemType: the first ssc:Annotation of the system's ssd:Annotations, of type
    # org.openmodelica, holding oms:Annotations/oms:SimulationInformation; a
    # FixedStepMaster with a description makes the system weakly coupled (FMI CS); without
    # it the type is none and the system cannot be added
    note = system.find(f"{SSD}Annotations").find(f"{SSC}Annotation")
    assert note.get("type") == "org.openmodelica"
    oms = note[0]
    assert etree.QName(oms).localname == "Annotations" and oms.prefix == "oms"
    info = oms.find(f"{{{oms.nsmap['oms']}}}SimulationInformation")
    master = info.find(f"{{{oms.nsmap['oms']}}}FixedStepMaster")
    assert master.prefix == "oms" and master.get("description")
    # importFromSSD_SimulationInformation: stepSize, read as a double
    assert float(master.get("stepSize")) == scenario.step
    names = {}
    for element in system.find(f"{SSD}Elements"):
        # System::importFromSnapshot: Components only (no nested System here), an FMU
        assert etree.QName(element).localname == "Component"
        assert element.get("type") in ("application/x-fmu-sharedlibrary", "")
        assert element.get("source") in z.namelist()
        # NewComponent: any other child is a wrong schema
        assert {etree.QName(c).localname for c in element} <= {
            "Connectors", "ElementGeometry", "ParameterBindings"}
        connectors = names[element.get("name")] = set()
        for con in element.iter(f"{SSD}Connector"):
            # NewConnector: these kinds and types only
            assert con.get("kind") in ("input", "output", "parameter", "calculatedParameter")
            types = [etree.QName(t).localname for t in con if t.prefix == "ssc"]
            assert len(types) == 1 and types[0] in ("Real", "Integer", "Boolean", "Enumeration")
            connectors.add(con.get("name"))
        for binding in element.iter(f"{SSD}ParameterBinding"):
            # importStartValuesHelper: every ssv:Parameter an ssv:Real, Integer or Boolean
            ssv = etree.fromstring(z.read(binding.get("source")))
            for p in ssv.iter(f"{SSV}Parameter"):
                kinds = [etree.QName(t).localname for t in p]
                assert kinds and kinds[0] in ("Real", "Integer", "Boolean"), p.get("name")
    # the connections join connectors that exist (addConnection)
    for c in system.find(f"{SSD}Connections"):
        assert c.get("startConnector") in names[c.get("startElement")]
        assert c.get("endConnector") in names[c.get("endElement")]
    # DefaultExperiment: start and stop; its first ssc:Annotation is not OMSimulator's, so
    # it is skipped
    exp = root.find(f"{SSD}DefaultExperiment")
    assert (float(exp.get("startTime")), float(exp.get("stopTime"))) == (0.0, STOP)


def test_the_omsimulator_check_can_fail(archive, tmp_path):
    """The same check on the archive without the system annotation fails."""
    root = ssd_root(archive)
    system = root.find(f"{SSD}System")
    system.remove(system.find(f"{SSD}Annotations"))
    bare = tmp_path / "bare.ssp"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(bare, "w") as dst:
        for item in src.namelist():
            data = src.read(item)
            dst.writestr(item, etree.tostring(root) if item == "SystemStructure.ssd" else data)
    with pytest.raises(AttributeError):
        test_archive_has_what_omsimulators_importer_reads(bare, None)
