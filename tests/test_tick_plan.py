"""The tick plan (quad_msgs_py.tick_plan) is the lockstep's one declaration of its roles: the
nodes subscribe and wait by it, and docs/architecture.md shows it."""
import re
from pathlib import Path

import pytest

from quad_launcher.graph import node_class
from quad_msgs_py.tick_plan import PLAN, ROLE, table
from quad_msgs_py.topics import (ATTITUDE_CMD, ATTITUDE_CONTROLLER, DIAGNOSTICS, GRAPH_TOPICS, IMU, ODOM,
                                 PARAMETER_EVENTS, POSITION_CONTROLLER, REFERENCE, ROTOR_SPEEDS, TRAJECTORY_GENERATOR,
                                 UNSTAMPED)

ROOT = Path(__file__).resolve().parents[1]


def test_the_architecture_page_shows_the_plan():
    page = (ROOT / "docs" / "architecture.md").read_text()
    shown = re.search(r"<!-- tick plan: tick_plan.table\(\) -->\n(.*?)\n<!-- end tick plan -->", page, re.S)
    assert shown and shown.group(1) == table(), f"paste into docs/architecture.md:\n{table()}"


def test_between_position_ticks_the_attitude_controller_needs_the_odometry_alone_and_the_position_roles_nothing():
    attitude, position = ROLE[ATTITUDE_CONTROLLER].needs(5), ROLE[POSITION_CONTROLLER].needs(5)
    assert attitude(10) == (ODOM.name, ATTITUDE_CMD.name) and attitude(13) == (ODOM.name,)
    assert position(10) == (ODOM.name, REFERENCE.name) and position(13) == ()
    assert ROLE[POSITION_CONTROLLER].needs(1)(13) == (ODOM.name, REFERENCE.name)  # every tick a position tick
    assert ROLE[TRAJECTORY_GENERATOR].needs(5)(13) == (ODOM.name,)  # the trigger of every tick


def test_a_mode_that_measures_more_waits_for_it_after_its_roles_inputs_in_the_plans_order():
    position, attitude = ROLE[POSITION_CONTROLLER], ROLE[ATTITUDE_CONTROLLER]
    measured = position.measured((ROTOR_SPEEDS, IMU))
    assert measured == (IMU, ROTOR_SPEEDS)
    assert position.needs(5, measured)(10) == (ODOM.name, REFERENCE.name, IMU.name, ROTOR_SPEEDS.name)
    assert position.needs(5, measured)(13) == ()  # a skipped tick stays skipped
    needs = attitude.needs(5, attitude.measured((ROTOR_SPEEDS,)))
    assert needs(10) == (ODOM.name, ATTITUDE_CMD.name, ROTOR_SPEEDS.name) and needs(13) == (ODOM.name, ROTOR_SPEEDS.name)
    with pytest.raises(ValueError, match="attitude_controller offers no measurement /quad/imu"):
        attitude.measured((IMU,))


@pytest.mark.slow
@pytest.mark.parametrize("role", PLAN, ids=lambda r: r.node)
def test_each_node_reads_its_roles_inputs_and_publishes_its_roles_outputs_and_no_other_graph_topic(ctx, role):
    node = node_class(role.node)(context=ctx)
    try:
        stamped = {t.name for t in GRAPH_TOPICS if t.cadence != UNSTAMPED}
        read = {s.topic_name for s in node.subscriptions if s.topic_name in stamped}
        assert read == {t.name for t in (*role.inputs, *role.between)}
        every_node = {DIAGNOSTICS.name, PARAMETER_EVENTS.name}  # each node's reports and parameter record
        assert set(node.publishers_by_topic) == {t.name for t in role.outputs} | every_node
    finally:
        node.destroy_node()


@pytest.mark.slow
@pytest.mark.parametrize("node_name", [POSITION_CONTROLLER, ATTITUDE_CONTROLLER])
def test_an_indi_controller_node_also_reads_what_its_mode_measures(ctx, node_name):
    from rclpy.parameter import Parameter
    node = node_class(node_name)(context=ctx, parameter_overrides=[Parameter("mode", value="indi")])
    try:
        stamped = {t.name for t in GRAPH_TOPICS if t.cadence != UNSTAMPED}
        read = {s.topic_name for s in node.subscriptions if s.topic_name in stamped}
        role = ROLE[node_name]
        assert read == {t.name for t in (*role.inputs, *role.between, *node.controller.measures)}
        assert node.controller.measures and set(node.controller.measures) <= set(role.measures)
    finally:
        node.destroy_node()
