"""Each node's clock on the lockstep's ticks, never on a /clock it did not publish (ours)."""
from __future__ import annotations

from typing import Any, Sequence

from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.time import Time

from quad_msgs_py.topics import CLOCK, SIMULATOR


class SimClock:
    """The sim-time clock of a node, set from the tick it computes (never from a /clock it did not
    publish: /clock is an output, for outside tools; a stranger's /clock moves no node's time).

    rclpy's TimeSource would move a use_sim_time node's clock on every /clock message, anyone's; a
    node adopted here keeps ROS time (use_sim_time) but loses its TimeSource's /clock subscription,
    and ``set`` moves every adopted clock to the stamp of the tick being computed."""

    def __init__(self) -> None:
        self.clocks: list[Any] = []

    def adopt(self, node: Node) -> bool:
        """Take over ``node``'s clock if it runs on sim time; returns whether it does."""
        if not node.get_parameter("use_sim_time").value:
            return False
        # The TimeSource's reader, the node's only subscription yet. It never subscribes again:
        # use_sim_time is read-only (quad_lockstep.ros_parameters refuses a change of it).
        for subscription in list(node.subscriptions):
            if subscription.topic_name == CLOCK.name:
                node.destroy_subscription(subscription)
        self.clocks.append(node.get_clock())
        return True

    def set(self, stamp: int) -> None:
        if not self.clocks:
            return
        now = Time(nanoseconds=stamp, clock_type=ClockType.ROS_TIME)
        for clock in self.clocks:
            clock.set_ros_time_override(now)


def share_clock(nodes: Sequence[Node]) -> None:
    """Nodes in one process with the simulator: its SimClock sets every node's clock at each tick it
    starts (one rclpy Time for all, instead of one per node and tick), and theirs set nothing. Their
    clocks still follow the lockstep's ticks only: the simulator starts tick k before any node
    computes it."""
    graph = [n for n in nodes if hasattr(n, "sim_clock")]  # the GraphNodes
    leader = next((n for n in graph if n.get_name() == SIMULATOR), None)
    if leader is None:
        return
    for node in graph:
        if node is not leader:
            leader.sim_clock.clocks += node.sim_clock.clocks
            node.sim_clock.clocks = []
