"""Which handshake and status messages come from the run's own participants (imports no rclpy; ours).

The launcher hands every node it starts, in the environment and never on the wire, a secret token
(:data:`RUN_TOKEN_ENV`: the user's own if the launcher's environment has one, else drawn for the run
by :func:`new_token`) and a nonce drawn for every run (:data:`RUN_NONCE_ENV`, :func:`new_nonce`).
Every DiagnosticStatus a participant sends on /lockstep/status or /diagnostics carries ``run`` (the
nonce), ``seq`` (a counter of the sender) and ``sig`` = HMAC-SHA256(token; name, message, level,
values), so the signature binds the run too (:meth:`RunToken.sign`). A receiver accepts a status only
if it names this run, the signature holds and its ``seq`` is newer than the last one accepted under
that name (:class:`Verifier`): a stranger on the domain, who sees every message, can neither forge
one nor replay an old one, and a message of another run with the same token is refused before its
``seq`` is looked at, so it cannot hold back the start. Without a token (a node started by hand, or
in a test) nothing is signed and everything is accepted.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from typing import Any

from quad_msgs_py.codecs import KeyValue

RUN_TOKEN_ENV = "QUAD_MRAC_RUN_TOKEN"  # the secret: the user's, or drawn by the launcher for its children
RUN_NONCE_ENV = "QUAD_MRAC_RUN_NONCE"  # drawn by the launcher for every run
RUN_NONCE_FILE = "run_nonce"  # OUT/run_nonce: the launcher writes the run's nonce there
RUN, SEQ, SIG = "run", "seq", "sig"
_SIGNATURE_KEYS = (RUN, SEQ, SIG)


def new_token() -> str:
    return secrets.token_hex(16)


def new_nonce() -> str:
    return secrets.token_hex(8)


def _digest(key: bytes, status: Any) -> str:
    parts = [status.name, status.message, bytes(status.level).hex()]
    parts += [f"{kv.key}={kv.value}" for kv in status.values if kv.key != SIG]
    return hmac.new(key, "\x1f".join(parts).encode(), hashlib.sha256).hexdigest()[:32]


class RunToken:
    """One sender's signing key (``token``; "" = unsigned), the run's ``nonce`` and its message counter."""

    def __init__(self, token: str = "", nonce: str = "") -> None:
        self.key = token.encode()
        self.nonce = nonce
        self._seq = 0

    @classmethod
    def from_env(cls) -> "RunToken":
        return cls(os.environ.get(RUN_TOKEN_ENV, ""), os.environ.get(RUN_NONCE_ENV, ""))

    @property
    def enabled(self) -> bool:
        return bool(self.key)

    def sign(self, status: Any) -> Any:
        """Add ``run``, ``seq`` and ``sig`` to a DiagnosticStatus (in place; returned)."""
        if self.key:
            self._seq += 1
            status.values = [kv for kv in status.values if kv.key not in _SIGNATURE_KEYS]
            status.values.append(KeyValue(key=RUN, value=self.nonce))
            status.values.append(KeyValue(key=SEQ, value=str(self._seq)))
            status.values.append(KeyValue(key=SIG, value=_digest(self.key, status)))
        return status

    def verifier(self) -> "Verifier":
        return Verifier(self.key, self.nonce)


def without_signature(values: dict[str, str]) -> dict[str, str]:
    """A status's key-values without ``run``, ``seq`` and ``sig``."""
    return {k: v for k, v in values.items() if k not in _SIGNATURE_KEYS}


class Verifier:
    """A receiver's check of signed statuses (its own record of the newest ``seq`` per name)."""

    def __init__(self, key: bytes, nonce: str = "") -> None:
        self.key, self.nonce = key, nonce
        self._newest: dict[str, int] = {}

    def problem(self, status: Any) -> str:
        """"" if ``status`` comes from a participant of this run and is new, else why not."""
        if not self.key:
            return ""
        values = {kv.key: kv.value for kv in status.values}
        sig, seq, run = values.get(SIG), values.get(SEQ, ""), values.get(RUN)
        if sig is None:
            return "not signed with the run's token"
        if run != self.nonce:
            return f"from another run (nonce {run!r}, this run's is {self.nonce!r})"
        if not hmac.compare_digest(sig, _digest(self.key, status)):
            return "wrong signature (not the run's token, or altered)"
        if not seq.isdigit() or int(seq) <= self._newest.get(status.name, 0):
            return f"replayed (seq {seq} after {self._newest.get(status.name, 0)})"
        self._newest[status.name] = int(seq)
        return ""
