"""The lockstep's bookkeeping in plain Python: which tick a stamp is, and the inputs of one tick.

Every message of tick k carries header.stamp = t_k = k / attitude_rate (as integer nanoseconds,
quad_msgs_py.codecs.stamp_ns). A node computes tick k when it holds every input it needs with that
exact stamp, never from "the latest message"; inputs that arrive early (the trajectory generator
publishes one tick ahead) wait in :class:`StampedInputs` until their tick comes.
"""
from __future__ import annotations

from typing import Callable, Iterable, Sequence

from quad_msgs_py.codecs import NS_PER_S, stamp_ns
from quad_msgs_py.rates import LockstepRates
from quad_msgs_py.validation import Conflict, Rejected, check_message, check_stamp


class TickSchedule:
    """Tick k at t_k = k * (1 / attitude_rate) (the float the simulator and the offline runner use);
    the position loop runs on ticks k % decimation == 0, decimation = attitude_rate / position_rate
    (a whole number, else ParameterError naming ``node``'s position_rate)."""

    def __init__(self, attitude_rate: float, position_rate: float | None = None, node: str = "") -> None:
        rates = LockstepRates(attitude_rate, position_rate or attitude_rate)
        rates.validate(node)
        self.tick_dt = rates.tick_dt
        self.decimation = rates.decimation
        self._ns_per_tick = NS_PER_S * self.tick_dt

    def time(self, k: int) -> float:
        """t_k [s]."""
        return k * self.tick_dt

    def stamp(self, k: int) -> int:
        """Stamp of tick k [ns]."""
        return stamp_ns(k * self.tick_dt)

    def tick(self, stamp: int) -> int:
        """The tick k of a stamp [ns]."""
        return round(stamp / self._ns_per_tick)

    def is_position_tick(self, k: int) -> bool:
        return k % self.decimation == 0


class StampedInputs:
    """Serialized inputs of a few topics, by stamp, until the tick that needs them has them all.

    ``put`` stores a message under its stamp; ``take`` returns the messages of one stamp for the
    given topics, or None while one is missing, and forgets that stamp and every older one.
    At most ``depth`` stamps wait per topic: more means an input is missing for good. A message
    that cannot be filed (stale, duplicate, no room) is Rejected (quad_msgs_py.validation); one
    that differs from the message its stamp already holds, or was computed from (the last ``depth``
    taken are kept to compare), is a Conflict."""

    def __init__(self, topics: Iterable[str], depth: int = 64) -> None:
        self._waiting: dict[str, dict[int, bytes]] = {t: {} for t in topics}
        self._used: dict[str, dict[int, bytes]] = {t: {} for t in topics}
        self._depth = depth
        self.consumed = -1  # the newest stamp taken [ns]

    def check_used(self, topic: str, stamp: int, data: bytes, rejected: Rejected) -> None:
        """For a message stamped at or before the newest tick taken: raise a Conflict if its tick
        was computed from a different message, else ``rejected``."""
        used = self._used[topic].get(stamp)
        if used is not None and used != bytes(data):
            raise Conflict(topic, f"stamped {stamp} ns, differs from the message that tick was computed from",
                           stamp) from rejected
        raise rejected

    def put(self, topic: str, stamp: int, data: bytes) -> None:
        if stamp <= self.consumed:
            raise Rejected(topic, f"stale: stamped {stamp} ns, arrived after tick {self.consumed} ns was computed",
                           stamp)
        waiting = self._waiting[topic]
        if stamp in waiting:
            if waiting[stamp] != bytes(data):
                raise Conflict(topic, f"two different messages stamped {stamp} ns", stamp)
            raise Rejected(topic, f"duplicate: two messages stamped {stamp} ns", stamp)
        if len(waiting) >= self._depth:
            raise Rejected(topic, f"{len(waiting)} messages wait for other inputs "
                                  f"(oldest stamped {min(waiting)} ns): an input is missing", stamp)
        waiting[stamp] = data

    def held(self) -> dict[str, int]:
        """Messages each topic holds for ticks not computed yet: after a run stopped at a tick, the
        topics at 0 are the inputs that never came."""
        return {topic: len(waiting) for topic, waiting in self._waiting.items()}

    def take(self, stamp: int, topics: Iterable[str]) -> list[bytes] | None:
        out = []
        for topic in topics:
            data = self._waiting[topic].get(stamp)
            if data is None:
                return None
            out.append(data)
        self.consumed = stamp
        for topic, data in zip(topics, out):
            used = self._used[topic]
            used[stamp] = data
            if len(used) > self._depth:
                del used[next(iter(used))]
        for waiting in self._waiting.values():
            if waiting:
                waiting.pop(stamp, None)
                if waiting and min(waiting) < stamp:  # inputs of ticks that needed none of them
                    for old in [s for s in waiting if s < stamp]:
                        del waiting[old]
        return out


class TickInputs:
    """A node's inputs tick by tick: ``needs(k)`` names the topics tick k computes from (empty: the
    node skips that tick). ``offer`` checks a message (quad_msgs_py.validation: its bytes, then its
    stamp: a tick at most ``horizon`` ticks after the newest computed, default four position
    periods), files it and returns (stamp, messages in the order of ``needs(k)``) once its tick has
    them all, else None; messages a tick does not need are dropped. A message that fails a check
    raises Rejected and changes nothing."""

    def __init__(self, schedule: TickSchedule, needs: Callable[[int], Sequence[str]], topics: Iterable[str],
                 horizon: int | None = None) -> None:
        self.schedule = schedule
        self._needs = needs
        self.inputs = StampedInputs(topics)
        self.horizon = 4 * schedule.decimation if horizon is None else horizon

    def offer(self, topic: str, data: bytes) -> tuple[int, list[bytes]] | None:
        stamp = check_message(topic, data)
        try:
            k = check_stamp(topic, stamp, self.schedule.tick_dt, self.inputs.consumed, self.horizon)
        except Rejected as exc:
            if 0 <= stamp <= self.inputs.consumed:
                self.inputs.check_used(topic, stamp, data, exc)
            raise
        needed = self._needs(k)
        if topic not in needed:
            return None
        self.inputs.put(topic, stamp, data)
        got = self.inputs.take(stamp, needed)
        return None if got is None else (stamp, got)

