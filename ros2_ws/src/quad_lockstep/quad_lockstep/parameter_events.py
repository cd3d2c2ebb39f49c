"""The lockstep's record of the nodes' parameters on /quad/parameter_events (ours).

rclpy publishes a node's parameter events on /parameter_events when it declares them, before
discovery has matched any recorder, and stamps them with the node's clock at that moment: a bag got
them by chance. Here each node publishes, as rcl_interfaces/ParameterEvent, its full parameter set
once (``new_parameters``, at its first tick, stamped t_0) and every accepted change
(``changed_parameters``, at the tick it takes effect, stamped t_k), on a graph topic whose published
counts the end handshake collects like every other: the bag holds each one, in either layout.
``node`` is the graph's own name of the node (``/position_controller``, without a namespace). The
parameters that say where a node writes (``spec(..., output=True)``) are left out: two runs that
differ only in their output directory record the same parameters.
"""
from __future__ import annotations

from typing import Iterable

from rclpy.parameter import Parameter

from quad_msgs_py.codecs import encode_parameter_event


def _fields(parameters: Iterable[Parameter]) -> list[tuple[str, int, object]]:
    return [(p.name, p.type_.value, p.value) for p in parameters]


def encode(stamp: int, node: str, new: Iterable[Parameter] = (), changed: Iterable[Parameter] = ()) -> bytes:
    """One ParameterEvent of node ``node`` stamped ``stamp`` [ns], serialized (CDR)."""
    return encode_parameter_event(stamp, "/" + node, _fields(new), _fields(changed))


def snapshot(node, outputs: set[str]) -> list[Parameter]:
    """Every parameter of the rclpy ``node`` but its ``outputs`` (where it writes), by name."""
    return node.get_parameters(sorted(set(node.list_parameters([], 0).names) - outputs))
