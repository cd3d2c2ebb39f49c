"""The graph as DDS shows it to a node (ours): rclpy names and QoS of the contract's topics, the
endpoints a node reports in the handshake, and the endpoints of strangers."""
from __future__ import annotations

from typing import Iterable

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from quad_lockstep import handshake as hs
from quad_lockstep import local_bus, membership
from quad_msgs_py.topics import (CONTROL_NODES, GRAPH_STATUS, GRAPH_TOPICS, RECORDER, SIMULATOR, QosProfile, Topic,
                                 graph_name, in_namespace)

_GRAPH_TOPIC_NAMES = frozenset(t.name for t in GRAPH_TOPICS)


def rclpy_qos(profile: QosProfile) -> QoSProfile:
    """topics.QosProfile -> rclpy QoSProfile of its history, depth, reliability and durability (the
    other policies: rclpy's defaults, the same as unset)."""
    return QoSProfile(history=HistoryPolicy[profile.history.upper()], depth=profile.depth,
                      reliability=ReliabilityPolicy[profile.reliability.upper()],
                      durability=DurabilityPolicy[profile.durability.upper()])


def ros_name(node: Node, topic: Topic) -> str:
    """The name ``node`` uses for the graph topic ``topic``: under the node's namespace."""
    return in_namespace(topic.name, node.get_namespace())


def endpoint_counts(node: Node) -> dict[str, int]:
    """The handshake's ``ready`` values of ``node``: matched endpoints of its graph-topic publishers
    (``pub.<topic>``, the in-process subscriptions of a LocalBus included) and subscriptions
    (``matched.<topic>``, the smallest over its subscriptions; an in-process one misses nothing)
    and how many subscriptions it has on each (``subs.<topic>``, in-process ones included), under
    the graph's own topic names (without the node's namespace)."""
    out: dict[str, int] = {}
    bus = local_bus.active()
    if hasattr(node, "refresh_publishers"):  # a GraphNode: before it reports them matched outside
        node.refresh_publishers()
    namespace = node.get_namespace()
    for pub in node.publishers:
        name = graph_name(pub.topic_name, namespace)
        if name in _GRAPH_TOPIC_NAMES:
            carried = bus is not None and bus.carries(pub.topic_name)
            local = len(bus.callbacks(pub.topic_name)) if carried else 0
            out[hs.PUB + name] = pub.get_subscription_count() + local
    for sub in node.subscriptions:
        name = graph_name(sub.topic_name, namespace)
        if name in _GRAPH_TOPIC_NAMES:
            key = hs.MATCHED + name
            out[key] = min(out.get(key, 1 << 30), sub.get_publisher_count())
            out[hs.SUBS + name] = out.get(hs.SUBS + name, 0) + 1
    for topic in bus.nodes_subscribing(node.get_name()) if bus is not None else ():
        name = graph_name(topic, namespace)
        if name in _GRAPH_TOPIC_NAMES:
            out[hs.SUBS + name] = out.get(hs.SUBS + name, 0) + bus.subscribers(topic).count(node.get_name())
    return out


PARTICIPANTS = (SIMULATOR, *CONTROL_NODES, RECORDER)


def foreign_publishers(node: Node, topic: str, ours: tuple[str, ...] = PARTICIPANTS,
                       signed: set[tuple[str, str]] | None = None) -> list[str]:
    """The publishers the graph shows on the graph topic ``topic`` (under ``node``'s namespace) that
    are not the run's: a node name none of ``ours`` has; in a signed run (``signed``: its members)
    a participant that name did not report; else a second publisher under one of our names (either
    may be the stranger). Each as "node 'NAME' gid HEX" (its DDS participant)."""
    out, seen = [], set()
    for info in node.get_publishers_info_by_topic(in_namespace(topic, node.get_namespace())):
        name = info.node_name
        if not membership.is_member(info, ours, signed) or (signed is None and name in seen):
            out.append(f"node '{name}' gid {membership.participant_of(info)}")
        seen.add(name)
    return out


def foreign_endpoints(node: Node, signed: set[tuple[str, str]], names: Iterable[str]) -> list[str]:
    """Endpoints of strangers on the graph's topics and the handshake's: every publisher that is not
    a member's (``names``: the members' names) nor a member's still unnamed one, and every
    subscription under a member's name in a participant that node did not report (a stranger's other
    subscriptions only listen):
    "node 'NAME' gid HEX (publisher|subscription on TOPIC)"."""
    names = set(names)
    out = []
    for topic in (*GRAPH_TOPICS, GRAPH_STATUS):
        name = ros_name(node, topic)
        for kind, infos in (("publisher", node.get_publishers_info_by_topic(name)),
                            ("subscription", node.get_subscriptions_info_by_topic(name))):
            out += [f"node '{i.node_name}' gid {membership.participant_of(i)} ({kind} on {topic.name})"
                    for i in infos if not membership.is_member(i, names, signed)
                    and not membership.unnamed_in_member_participant(i, signed)
                    and (kind == "publisher" or i.node_name in names)]
    return out
