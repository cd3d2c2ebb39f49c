"""Other nodes' parameters read and changed through their own ROS 2 parameter services (ours): the
live view's parameter capability (quad_bag.live_view) goes through here, so a change from a viewer
meets the same checks as any ``/set_parameters`` client's (quad_lockstep.ros_parameters) and is
recorded by the node as every change is.

A parameter is named ``NODE.PARAM`` (``position_controller.nn.gamma_w``), as ``--set`` names it.
Only the read-write parameters are listed: the live ones. The calls block the calling thread until
the node answers, so they come from a thread other than the executor's (the server's own).
"""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python

ANSWER_GUARD = 60.0  # s: a hang guard for one service call (a loaded machine answers in well under it)
_SERVICES = {"list": (ListParameters, "list_parameters"), "describe": (DescribeParameters, "describe_parameters"),
             "get": (GetParameters, "get_parameters"), "set": (SetParameters, "set_parameters")}


class RemoteParameterError(RuntimeError):
    """A parameter the nodes do not have, or a node that does not answer (one line)."""


class RemoteParameters:
    """The read-write parameters of ``nodes`` (names relative to ``node``'s namespace) through ``node``."""

    def __init__(self, node: Node, nodes: list[str]) -> None:
        self.nodes = list(nodes)
        self._by_node = {name: {kind: node.create_client(srv, f"{name}/{suffix}")
                                for kind, (srv, suffix) in _SERVICES.items()} for name in self.nodes}

    def _call(self, target: str, kind: str, request: Any) -> Any:
        client = self._by_node[target][kind]
        if not client.wait_for_service(timeout_sec=ANSWER_GUARD):
            raise RemoteParameterError(f"{target} offers no {kind} service")
        response = client.call(request, timeout_sec=ANSWER_GUARD)
        if response is None:
            raise RemoteParameterError(f"{target} did not answer within {ANSWER_GUARD:g} s")
        return response

    def _split(self, full: str) -> tuple[str, str]:
        target, _, name = full.partition(".")
        if target not in self._by_node or not name:
            raise RemoteParameterError(f"'{full}' is not NODE.PARAM with NODE one of {', '.join(self.nodes)}")
        return target, name

    def live_names(self) -> list[str]:
        """Every read-write parameter of every node, as NODE.PARAM."""
        out = []
        for target in self.nodes:
            names = list(self._call(target, "list", ListParameters.Request()).result.names)
            described = self._call(target, "describe", DescribeParameters.Request(names=names)).descriptors
            out += [f"{target}.{d.name}" for d in described if not d.read_only and d.name != "use_sim_time"]
        return out

    def get(self, names: list[str]) -> dict[str, Any]:
        """NODE.PARAM -> its value now (Python: float, int, bool, str, list); the unknown ones left out."""
        by_node: dict[str, list[str]] = {}
        for full in names:
            target, name = self._split(full)
            by_node.setdefault(target, []).append(name)
        out = {}
        for target, params in by_node.items():
            values = self._call(target, "get", GetParameters.Request(names=params)).values
            out.update({f"{target}.{n}": parameter_value_to_python(v) for n, v in zip(params, values)
                        if v.type != ParameterType.PARAMETER_NOT_SET})
        return out

    def set(self, full: str, value: Any) -> str:
        """Ask the node to take ``value``: "" if it did, else its reason (or why it was not asked).
        A whole number for a double parameter is sent as a double, as a viewer's JSON cannot tell."""
        target, name = self._split(full)
        (current,) = self._call(target, "get", GetParameters.Request(names=[name])).values
        if current.type == ParameterType.PARAMETER_NOT_SET:
            return f"{target} has no parameter '{name}'"
        if current.type == ParameterType.PARAMETER_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        elif current.type == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list):
            value = [float(v) for v in value]
        try:
            message: ParameterMsg = Parameter(name, value=value).to_parameter_msg()
        except TypeError as exc:
            return f"{full} = {value!r}: {exc}"
        (result,) = self._call(target, "set", SetParameters.Request(parameters=[message])).results
        return "" if result.successful else result.reason
