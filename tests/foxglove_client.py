"""A Foxglove WebSocket client written from the protocol's public description, with no project code
(the test suite's viewer: tests/test_live_view.py; scripts/bench_live_view.py runs it as a process).

RFC 6455: the opening handshake and the framing over a plain socket (client frames masked, pings
answered, fragments joined). The Foxglove WebSocket protocol: subprotocol ``foxglove.sdk.v1``
(formerly ``foxglove.websocket.v1``); the server's ``advertise`` JSON op lists channels (id,
topic, encoding, schemaName, schema, schemaEncoding), the client's ``subscribe`` op takes
(subscription id, channel id) pairs, and each message comes as a binary ``messageData`` frame:
opcode 1, subscription id u32 LE, log time u64 LE, payload. Payloads are decoded by rosbags from
the type built out of the advertised ``ros2msg`` schema text. With the ``parameters`` capability the
client's ``getParameters`` / ``setParameters`` ops (``parameters``: name, value; an ``id``) are
answered by ``parameterValues`` (the same ``id``), and a server's ``status`` op (level 0 info,
1 warning, 2 error; ``message``) tells what went wrong.

    .venv/bin/python tests/foxglove_client.py --port PORT   # every topic until the server closes: counts as JSON
"""
from __future__ import annotations

import argparse
import base64
import hashlib
import json
import os
import socket
import struct
import sys
import time

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

HANG_GUARD = 600.0  # s: a loaded 2-core machine with a cold numba cache takes minutes to start a run
WS_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"  # RFC 6455, section 1.3
SUBPROTOCOL = "foxglove.sdk.v1"
OP_TEXT, OP_BINARY, OP_CLOSE, OP_PING, OP_PONG = 0x1, 0x2, 0x8, 0x9, 0xA
MESSAGE_DATA = 0x01  # the first byte of a binary messageData frame


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FoxgloveClient:
    """A minimal Foxglove WebSocket client (no project code): connect, subscribe, read messages."""

    def __init__(self, port: int, host: str = "127.0.0.1", timeout: float = HANG_GUARD) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                           f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                           f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            assert chunk, f"connection closed during the handshake: {head!r}"
            head += chunk
        head, self._buffer = head.split(b"\r\n\r\n", 1)
        status, *header_lines = head.decode().split("\r\n")
        headers = {k.strip().lower(): v.strip() for k, v in (line.split(":", 1) for line in header_lines)}
        assert status.split()[1] == "101", status
        accept = base64.b64encode(hashlib.sha1((key + WS_GUID).encode()).digest()).decode()
        assert headers["sec-websocket-accept"] == accept
        assert headers["sec-websocket-protocol"] == SUBPROTOCOL
        self.channels: dict[str, dict] = {}  # topic -> its advertised channel
        self.subscriptions: dict[int, str] = {}  # subscription id -> topic
        self.closed = False

    def _read(self, n: int) -> bytes:
        while len(self._buffer) < n:
            chunk = self.sock.recv(1 << 16)
            if not chunk:
                raise EOFError("the server closed the connection")
            self._buffer += chunk
        out, self._buffer = self._buffer[:n], self._buffer[n:]
        return out

    def _send_frame(self, opcode: int, payload: bytes) -> None:
        """A client frame: FIN, masked (RFC 6455 5.3: every client frame is masked)."""
        n = len(payload)
        length = bytes([0x80 | n]) if n < 126 else (bytes([0x80 | 126]) + struct.pack(">H", n) if n < 1 << 16
                                                    else bytes([0x80 | 127]) + struct.pack(">Q", n))
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(bytes([0x80 | opcode]) + length + mask + masked)

    def send_json(self, message: dict) -> None:
        self._send_frame(OP_TEXT, json.dumps(message).encode())

    def next_message(self) -> tuple[int, bytes] | None:
        """The next data message (opcode, payload), fragments joined, pings answered; None once the
        server closed the connection."""
        if self.closed:
            return None
        parts, first_opcode = [], None
        try:
            while True:
                b0, b1 = self._read(2)
                opcode, n = b0 & 0x0F, b1 & 0x7F
                if n == 126:
                    (n,) = struct.unpack(">H", self._read(2))
                elif n == 127:
                    (n,) = struct.unpack(">Q", self._read(8))
                mask = self._read(4) if b1 & 0x80 else None
                payload = self._read(n)
                if mask:
                    payload = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
                if opcode == OP_CLOSE:
                    self.closed = True
                    return None
                if opcode == OP_PING:
                    self._send_frame(OP_PONG, payload)
                    continue
                if opcode == OP_PONG:
                    continue
                if first_opcode is None:
                    first_opcode = opcode
                parts.append(payload)
                if b0 & 0x80:  # FIN
                    return first_opcode, b"".join(parts)
        except (EOFError, ConnectionResetError):
            self.closed = True
            return None

    def subscribe(self, topic: str) -> None:
        sub_id = len(self.subscriptions) + 1
        self.subscriptions[sub_id] = topic
        self.send_json({"op": "subscribe", "subscriptions": [{"id": sub_id, "channelId": self.channels[topic]["id"]}]})

    def messages(self, wanted: set[str] | None = None):
        """(topic, log time, payload) of every messageData frame, subscribing to each topic of
        ``wanted`` (None: every topic) as it is advertised, until the server closes."""
        while (message := self.next_message()) is not None:
            opcode, payload = message
            if opcode == OP_TEXT:
                op = json.loads(payload)
                if op.get("op") == "advertise":
                    for channel in op["channels"]:
                        self.channels[channel["topic"]] = channel
                        if wanted is None or channel["topic"] in wanted:
                            self.subscribe(channel["topic"])
            elif opcode == OP_BINARY and payload[0] == MESSAGE_DATA:
                sub_id, log_time = struct.unpack_from("<IQ", payload, 1)
                yield self.subscriptions[sub_id], log_time, payload[13:]

    def next_op(self, ops: set[str]) -> dict | None:
        """The next JSON message whose ``op`` is one of ``ops`` (advertised channels noted on the way,
        message data skipped); None once the server closed the connection."""
        while (message := self.next_message()) is not None:
            opcode, payload = message
            if opcode == OP_TEXT:
                op = json.loads(payload)
                if op.get("op") == "advertise":
                    self.channels.update({c["topic"]: c for c in op["channels"]})
                if op.get("op") in ops:
                    return op
        return None

    def close(self) -> None:
        self.sock.close()


def decoder(channel: dict):
    """A CDR decoder built from the advertised schema alone (rosbags, an empty type store)."""
    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    return lambda payload: store.deserialize_cdr(payload, channel["schemaName"])


def connect(port: int, host: str = "127.0.0.1", timeout: float = HANG_GUARD) -> FoxgloveClient:
    """A client once the server accepts (it may not listen yet: refused connections are retried)."""
    end = time.monotonic() + timeout
    while True:
        try:
            return FoxgloveClient(port, host, timeout)
        except ConnectionRefusedError:
            if time.monotonic() > end:
                raise
            time.sleep(0.01)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="A Foxglove viewer: every topic until the server closes")
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--host", default="127.0.0.1")
    args = ap.parse_args(argv)
    client = connect(args.port, args.host)
    counts: dict[str, int] = {}
    for topic, _, _ in client.messages():
        counts[topic] = counts.get(topic, 0) + 1
    print(json.dumps({"messages": sum(counts.values()), "per_topic": counts}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
