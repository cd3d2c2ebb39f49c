"""The live view of a run (ours): what the recorder writes into the bag, served as it comes on a
Foxglove WebSocket server (the ``foxglove-sdk`` package; imports no rclpy).

Each recorded topic is one channel: message encoding ``cdr``, and its type's schema from
:func:`quad_bag.schema.message_definition`, the text the bag writer stores (encoding ``ros2msg``),
so the shipped layout (config/foxglove/) reads the live run and its bag alike. The recorder hands
every message over with the bytes and the log time it writes into the bag (sim time by default),
so the viewer's timeline is the flight's own.

The topics known at the start (the graph's contract topics the recorder records) are advertised
before the server listens: foxglove-sdk 0.30.3 can advertise a channel created while a client
connects without taking that client's subscription to it ("Unknown channel ID", measured), so
only a topic that appears later (a stranger's under /foreign, an ``extra_topics`` match) can meet
that race, and a viewer that reconnects has it.

Parameters (the protocol's parameter capability), when the recorder hands over a ``parameters``
access (quad_lockstep.remote_parameters): the viewer lists and reads the graph's live parameters as
``NODE.PARAM`` and sets them through the node's own ``/set_parameters``, so a change meets the
checks of any client's; a refusal comes back as an error status with the node's reason, and the
reply holds the value the node keeps.

Back-pressure (docs/live_view.md): :meth:`LiveView.log` only queues the message for each
subscribed client and returns; the SDK sends from its own threads. A client's queue holds
``backlog`` messages; when it is full the oldest is dropped (the SDK's policy for a slow client),
and a client whose control queue fills is disconnected. A slow or vanished viewer loses its own
messages; the recorder, the bag and the run never wait for it.
"""
from __future__ import annotations

import errno
import socket
import threading
from typing import Any, Protocol

from quad_bag.schema import message_definition

DEFAULT_HOST = "127.0.0.1"  # the SDK's default and the app's default connection: this machine only
SERVER_NAME = "quad-mrac"
MESSAGE_ENCODING = "cdr"
BACKLOG = 1024  # messages queued per client before the oldest is dropped (the SDK's default)


class LiveViewError(ValueError):
    """An address the live view cannot serve on (one line: the address and why)."""


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (``[::1]:8765`` for an IPv6 literal) as (host, port); the host defaults to
    :data:`DEFAULT_HOST`."""
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if (sep and not host) or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise LiveViewError(f"{text!r} is not [HOST:]PORT with PORT in 1-65535")
    return host or DEFAULT_HOST, int(port)


def format_address(host: str, port: int) -> str:
    """``HOST:PORT`` as :func:`parse_address` reads it back (an IPv6 literal in brackets)."""
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def check_address(host: str, port: int) -> None:
    """LiveViewError unless a server can listen on ``host:port`` now: the host resolves to an
    address of this machine and the port is free there. Binds with SO_REUSEADDR, as the SDK's
    listener does (a port held only by connections in TIME_WAIT is free to both)."""
    try:
        addresses = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise LiveViewError(f"{format_address(host, port)}: unknown host {host} ({exc.strerror})") from None
    problems = []
    for family, kind, proto, _, address in addresses:
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(address)
                return
            except OSError as exc:
                problems.append(exc)
    first, where = problems[0], format_address(host, port)
    if first.errno == errno.EADDRINUSE:
        raise LiveViewError(f"{where}: the port is in use")
    if first.errno == errno.EADDRNOTAVAIL:
        raise LiveViewError(f"{where}: {host} is not an address of this machine")
    raise LiveViewError(f"{where}: cannot listen there ({first.strerror or first})")


class ParameterAccess(Protocol):
    """What the live view needs of the graph's parameters (quad_lockstep.remote_parameters)."""

    def live_names(self) -> list[str]: ...
    def get(self, names: list[str]) -> dict[str, Any]: ...
    def set(self, name: str, value: Any) -> str: ...


class _ParameterListener:
    """The server's parameter requests, answered from a ParameterAccess on the server's thread."""

    def __init__(self, view: "LiveView", access: ParameterAccess) -> None:
        self.view, self.access = view, access

    def _as_parameters(self, values: dict[str, Any]) -> list[Any]:
        sdk = self.view._sdk
        return [sdk.Parameter(name, value=v, type=sdk.ParameterType.Float64 if isinstance(v, float) else
                              sdk.ParameterType.Float64Array if isinstance(v, list) and v and
                              all(isinstance(x, float) for x in v) else None) for name, v in values.items()]

    def on_get_parameters(self, client: Any, param_names: list[str], request_id: str | None = None) -> list[Any]:
        try:
            return self._as_parameters(self.access.get(param_names or self.access.live_names()))
        except RuntimeError as exc:
            self.view.status(str(exc))
            return []

    def on_set_parameters(self, client: Any, parameters: list[Any], request_id: str | None = None) -> list[Any]:
        names = []
        for parameter in parameters:
            try:
                reason = self.access.set(parameter.name, parameter.get_value())
            except RuntimeError as exc:
                reason = str(exc)
            if reason:
                self.view.status(f"{parameter.name} = {parameter.get_value()!r} refused: {reason}")
            names.append(parameter.name)
        return self.on_get_parameters(client, names, request_id) if names else []


class LiveView:
    """A Foxglove WebSocket server on ``host:port`` with a channel per topic added, in a foxglove
    Context of its own (nothing else in the process logs to it); ``topics`` (name -> type
    ``pkg/msg/Type``) are advertised before it listens."""

    def __init__(self, host: str, port: int, topics: dict[str, str] | None = None, backlog: int = BACKLOG,
                 parameters: ParameterAccess | None = None) -> None:
        # imported here: the processes that only check a recorder's parameters never load the SDK
        import foxglove
        self._sdk = foxglove
        self.context = foxglove.Context()
        self._channels: dict[str, tuple[str, Any]] = {}  # topic -> (its type, its foxglove.Channel)
        self._closed = False
        for topic, type_name in (topics or {}).items():
            self.add_topic(topic, type_name)
        try:
            extra = {} if parameters is None else {
                "capabilities": [foxglove.websocket.Capability.Parameters],
                "server_listener": _ParameterListener(self, parameters)}
            self.server = foxglove.start_server(name=SERVER_NAME, host=host, port=port, context=self.context,
                                                message_backlog_size=backlog, **extra)
        except RuntimeError as exc:  # the SDK's FoxgloveError: "Failed to bind port: ..."
            check_address(host, port)  # our line for a bad host or a port in use
            raise LiveViewError(f"{format_address(host, port)}: {str(exc).split(': ', 1)[-1]}") from None
        self.address = format_address(host, self.server.port)

    def add_topic(self, topic: str, type_name: str) -> None:
        """Advertise ``topic`` as of type ``type_name`` (again with the same type: nothing changes;
        with another, as the bag then has it, the channel is advertised anew)."""
        known = self._channels.get(topic)
        if known is not None and known[0] == type_name:
            return
        if known is not None:
            known[1].close()
        definition = message_definition(type_name)  # raises SchemaError as the bag writer would
        schema = self._sdk.Schema(name=type_name, encoding=definition.encoding, data=definition.text.encode())
        self._channels[topic] = (type_name, self._sdk.Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING,
                                                               context=self.context))

    def log(self, topic: str, data: bytes, log_time: int) -> None:
        """Queue one message (CDR bytes) for the clients subscribed to ``topic``; never waits."""
        self._channels[topic][1].log(data, log_time=log_time)

    def status(self, message: str) -> None:
        """An error status to every client (a refused parameter change, with its reason)."""
        self.server.publish_status(message, self._sdk.StatusLevel.Error)

    def close(self) -> None:
        """Stop the server (its clients see the connection close) without waiting for it: the SDK's
        ``stop()`` waits for every client's queue to go out, which a client that stopped reading
        never lets happen (measured: over 115 s), so it runs in a daemon thread of its own, which
        the process's exit ends at the latest. Idempotent."""
        if not self._closed:
            self._closed = True
            threading.Thread(target=self.server.stop, name="live-view-stop", daemon=True).start()
