"""quad_msgs_py.parameters: the same config means the same thing to nodes and the offline runner."""
import pytest

from quad_msgs_py.parameters import (ConfigError, ParameterError, flatten, from_flat, load_params_file,
                                     node_params, parse_override)
from quad_mrac.position_controller_template import PositionControllerParams

NODES = ("position_controller", "simulator")


def test_flatten_uses_dotted_names_for_nested_dataclasses():
    flat = flatten(PositionControllerParams())
    assert flat["mode"] == "case1"
    assert flat["nn.hidden"] == 50
    assert flat["reference_model.omega_n"] == 5.0


def test_from_flat_round_trips_and_coerces_int_to_float():
    p = from_flat(PositionControllerParams, {"nn.gamma_w": 3, "mode": "case2"}, "position_controller")
    assert p.nn.gamma_w == 3.0 and isinstance(p.nn.gamma_w, float)
    assert p.mode == "case2"
    assert from_flat(PositionControllerParams, flatten(p), "position_controller") == p


@pytest.mark.parametrize("name,value,needle", [
    ("mode", "fuzzy", "baseline | case1 | case2 | indi | l1_se3 | pid | pid_nn | se3"),
    ("nn.hidden", 0, ">= 1"),
    ("nn.hidden", 2.5, "int"),
    ("gravity", -1.0, "> 0.0"),
    ("reference_model.omega_n", "fast", "float"),
    ("no_such_param", 1, "declared parameters"),
])
def test_bad_values_name_node_parameter_value_and_what_is_allowed(name, value, needle):
    with pytest.raises(ParameterError) as err:
        from_flat(PositionControllerParams, {name: value}, "position_controller")
    text = str(err.value)
    assert "position_controller" in text and f"'{name}'" in text and repr(value) in text
    assert needle in text


def test_params_file_wildcard_node_entry_and_override(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("/**:\n  ros__parameters:\n    nominal_mass: 0.05\n    unrelated: 1\n"
                 "position_controller:\n  ros__parameters:\n    mode: pid\n    nn:\n      hidden: 7\n")
    cfg = load_params_file(f)
    flat = node_params(cfg, "position_controller", PositionControllerParams, NODES,
                       ["position_controller.nn.hidden=9", "simulator.duration=3"])
    assert flat == {"nominal_mass": 0.05, "mode": "pid", "nn.hidden": 9}


def test_config_errors_are_one_line(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_params_file(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_params_file(bad)
    typo = tmp_path / "typo.yaml"
    typo.write_text("positon_controller:\n  ros__parameters:\n    mode: pid\n")
    with pytest.raises(ConfigError, match="unknown node 'positon_controller'"):
        node_params(load_params_file(typo), "simulator", PositionControllerParams, NODES)
    with pytest.raises(ConfigError, match="NODE.PARAM=VALUE"):
        parse_override("mode=pid")


def test_nested_defaults_of_the_parent_survive_a_partial_override():
    from quad_mrac.attitude_controller_template import AttitudeControllerParams
    default = AttitudeControllerParams()
    p = from_flat(AttitudeControllerParams, {"mrac.nn.gamma_w": 3.0}, "attitude_controller")
    assert p.mrac.nn.gamma_w == 3.0
    assert p.mrac.nn.hidden == default.mrac.nn.hidden != 50  # the attitude NN's own default
    assert p.mrac.reference_model == default.mrac.reference_model


def test_exponent_without_a_dot_is_a_float_as_in_ros2():
    assert parse_override("position_controller.nn.gamma_v=1e-8")[2] == 1e-8
    assert parse_override("position_controller.nn.hidden=5")[2] == 5


def test_layered_params_files_later_wins_per_parameter_and_keeps_the_rest(tmp_path):
    base, top = tmp_path / "base.yaml", tmp_path / "top.yaml"
    base.write_text("/**:\n  ros__parameters:\n    position_rate: 100.0\n"
                    "simulator:\n  ros__parameters:\n    duration: 5.0\n    vehicle:\n      mass: 0.063\n"
                    "      inertia: [1.0, 2.0, 3.0]\n")
    top.write_text("/simulator:\n  ros__parameters:\n    vehicle:\n      inertia: [4.0, 5.0, 6.0]\n"
                   "/**:\n  ros__parameters:\n    position_rate: 200.0\n")
    tree = load_params_file([base, top])
    assert tree["simulator"] == {"duration": 5.0, "vehicle.mass": 0.063, "vehicle.inertia": [4.0, 5.0, 6.0]}
    assert tree["/**"] == {"position_rate": 200.0}
    assert load_params_file([top, base])["simulator"]["vehicle.inertia"] == [1.0, 2.0, 3.0]  # order matters
    assert load_params_file(base) == load_params_file([base])


def test_any_namespace_entries_of_layered_files_name_the_same_node(tmp_path):
    """``/**/simulator`` (rcl: any namespace), ``/simulator`` and ``simulator`` are one node, in one
    file (merged, the later entry winning) and across layered files (the later file winning)."""
    base, top = tmp_path / "base.yaml", tmp_path / "top.yaml"
    base.write_text("simulator:\n  ros__parameters:\n    duration: 5.0\n    vehicle:\n      mass: 0.063\n"
                    "/**/simulator:\n  ros__parameters:\n    duration: 6.0\n")
    top.write_text("/**/simulator:\n  ros__parameters:\n    vehicle:\n      mass: 0.07\n")
    assert load_params_file(base) == {"simulator": {"duration": 6.0, "vehicle.mass": 0.063}}
    assert load_params_file([base, top]) == {"simulator": {"duration": 6.0, "vehicle.mass": 0.07}}
    with pytest.raises(ConfigError, match="is a directory, not a parameter file"):
        load_params_file([base, tmp_path])
