"""The port-reference resolver every layer uses."""

from components.cabin_robot import CabinRobot
from orchestrator.cosim.ports import PortRef, flat_names, parse_port_ref, split_index
from orchestrator.cosim.units import flat_variables


def test_parse_port_ref():
    assert parse_port_ref("plant.Pa[3]") == PortRef("plant", "Pa[3]")
    assert str(parse_port_ref("plant.Pa")) == "plant.Pa"
    for bad in ("plant", ".Pa", "plant.", ""):
        assert parse_port_ref(bad) is None


def test_split_index():
    assert split_index("Pa[3]") == ("Pa", 2)
    assert split_index("J0[30]") == ("J0", 29)
    assert split_index("gamma") == ("gamma", 0)


def test_flat_names_port_element_and_unknown():
    variables = flat_variables(CabinRobot)
    assert flat_names(variables, "Pa") == [f"Pa[{i}]" for i in range(1, 6)]
    assert flat_names(variables, "Pa[4]") == ["Pa[4]"]
    assert flat_names(variables, "nope") == []


def test_feedthrough_flattens_depends_on():
    deps = CabinRobot.feedthrough()
    assert deps["Pa[2]"] == ("attitude[1]", "attitude[2]", "attitude[3]")
    assert deps["Pa_dot[1]"] == tuple(f"qdot[{i}]" for i in range(1, 7)) + deps["Pa[2]"]
    assert deps["q[1]"] == ()
    assert "qdot[1]" not in deps  # inputs have no entry
