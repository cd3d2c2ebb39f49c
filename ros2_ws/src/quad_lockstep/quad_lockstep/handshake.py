"""The start and end handshake of the lockstep, as plain logic (the rclpy side is graph_node.py).

Topic :data:`quad_msgs_py.topics.GRAPH_STATUS` (DiagnosticStatus, transient_local; not recorded).
Each message: ``name`` = the sending node, ``message`` = a phase, ``values`` = key-values.

Start. Until the run starts, every node reports the matching state of its endpoints on graph topics
whenever it changes (phase ``ready``): ``pub.<topic>`` = subscriptions its publisher is matched with,
``matched.<topic>`` = publishers its subscription(s) are matched with (the smallest if several),
``subs.<topic>`` = how many subscriptions it has there. The simulator starts tick 0 only when
:func:`start_blockers` finds nothing missing: every expected node reported; each of their
subscriptions sees every publisher the graph shows on its topic; each publisher is matched with
every subscription on its topic, as many as the graph shows or the reports count, whichever is more
(so the recorder, the TimeSource /clock subscriptions and every downstream node get tick 0; a graph
that has not discovered a subscription yet cannot lower the count); and, if a recorder is
expected, it reported too and subscribes to every graph topic it records (``records``). Matching
is checked from both ends because DDS discovery is not symmetric: a writer may already send to a
reader that has not matched the writer yet, and that reader drops the samples (they come back only
with a later heartbeat, if they are still in the writer's history). A writer that matches a
volatile reader only after a write counts that sample as acknowledged by it, and the reader never
gets it. Then it sends ``running``.

End. At t_end (or on divergence or abort) the simulator sends phase ``end`` with ``status``; every
node answers phase ``final`` with its counts ``published.<topic>`` and its compute statistics
(:func:`final_values`), and finishes. The simulator waits for these (``final_timeout``) and publishes
on /diagnostics the run status with ``published.<topic>`` for every graph topic: each node's own
count, as reported (a topic whose node never answered is reported as -1 and named in the reason).

Closed. The recorder says ``closed`` (its counts) once its bag is on disk; until then (at most
quad_lockstep.runner's flush time) the nodes that saw it report stay alive, so that their
writers can still resend what a lagging recorder lacks (after a kill, a dead reader never
acknowledges, so a node's own flush cannot tell when the recorder has everything).

Abort. A node that got two different messages for one tick on one topic sends phase ``abort`` with
``reason`` (naming topic, tick and the foreign publishers), and so does the recorder when it cannot
write its bag: the simulator ends the run ``aborted`` (if it already sent ``end``, the run it
reports once the finals came is ``aborted``).

Every message is signed with the run's token (quad_lockstep.run_token); receivers ignore, and report
as an intrusion, any that is not.
"""
from __future__ import annotations

from typing import Iterable, Mapping

from quad_msgs_py.run_status import PUBLISHED_PREFIX as PUBLISHED  # the run status's counts, same keys
from quad_msgs_py.topics import EVERY_NODE, GRAPH_TOPICS, RECORDER

READY, RUNNING, END, FINAL, ABORT, CLOSED = "ready", "running", "end", "final", "abort", "closed"
JOINED = "lockstep running"
"""What a node prints on stdout (``[<node>] lockstep running``) when it sees the simulator's
``running``: the launcher's sign that an external simulator joined (quad_launcher.supervisor)."""
PUB, MATCHED, SUBS = "pub.", "matched.", "subs."
HELD = "held."  # a node's ``final`` key: input messages of each topic still waiting for their tick
RECORDS = "records"  # the recorder's ``ready`` key: the graph topics it records, comma-separated


def absent(reports: Mapping[str, object], expected: Iterable[str], expect_recorder: bool) -> list[str]:
    """The expected nodes (and the recorder, if ``expect_recorder``) that have not reported."""
    return [n for n in (*expected, *([RECORDER] if expect_recorder else [])) if n not in reports]


def start_blockers(reports: Mapping[str, Mapping[str, str]], expected: Iterable[str],
                   graph_subscriptions: Mapping[str, list[str]], expect_recorder: bool,
                   graph_publishers: Mapping[str, int] | None = None) -> list[str]:
    """What keeps tick 0 from starting (empty: start).

    reports: node -> its latest ``ready`` values (the simulator's own included);
    expected: nodes that must have reported (the recorder is added if ``expect_recorder``);
    graph_subscriptions: topic -> names of the nodes of every subscription the graph shows on it
    (one entry per subscription; the reports' ``subs.<topic>`` may count more); graph_publishers:
    topic -> publishers the graph shows on it (at least one is always needed)."""
    blockers = [f"node '{n}' has not reported" for n in absent(reports, expected, expect_recorder)]
    publishers = graph_publishers or {}
    for node, values in sorted(reports.items()):
        for key, value in values.items():
            if not key.startswith(MATCHED):
                continue
            topic, seen = key[len(MATCHED):], int(value)
            needed = max(1, publishers.get(topic, 1))
            if seen < needed:
                what = "no publisher" if seen == 0 else f"{seen} of {needed} publishers"
                blockers.append(f"{node}: its subscription to {topic} sees {what}")
    reported = {t.name: sum(int(values.get(SUBS + t.name, 0)) for values in reports.values()) for t in GRAPH_TOPICS}
    for node, values in sorted(reports.items()):
        for topic in GRAPH_TOPICS:
            subscriptions = graph_subscriptions.get(topic.name, [])
            needed = max(len(subscriptions), reported[topic.name])
            if PUB + topic.name not in values or not needed:
                continue
            matched = int(values[PUB + topic.name])
            if matched < needed:
                blockers.append(f"{node}: {topic.name} matched with {matched} of {needed} subscriptions "
                                f"(the graph shows {', '.join(sorted(subscriptions)) or 'none'})")
    if expect_recorder:
        records = reports.get(RECORDER, {}).get(RECORDS)  # its include/exclude (all until it reported)
        wanted = [t.name for t in GRAPH_TOPICS] if records is None else [t for t in records.split(",") if t]
        unsubscribed = [t for t in wanted if RECORDER not in graph_subscriptions.get(t, [])]
        if unsubscribed:
            blockers.append(f"{RECORDER} does not subscribe to {', '.join(unsubscribed)}")
    return blockers


def final_values(published: Mapping[str, int], ticks: int, compute_s: float, compute_max_s: float,
                 held: Mapping[str, int] | None = None) -> dict:
    """A node's ``final`` report: its published counts, the ticks it computed and their cost, and
    the input messages it ``held`` for ticks it did not compute (if it has inputs)."""
    values: dict = {PUBLISHED + topic: n for topic, n in published.items()}
    values.update({HELD + topic: n for topic, n in (held or {}).items()})
    values.update(ticks=ticks, compute_total_s=compute_s, compute_max_us=compute_max_s * 1e6,
                  compute_mean_us=compute_s / ticks * 1e6 if ticks else 0.0)
    return values


def published_counts(finals: Mapping[str, Mapping[str, str]]) -> tuple[dict[str, int], list[str]]:
    """Every graph topic's published count from the nodes' ``final`` reports (the simulator's own
    included), summed over the nodes that report one (a node may publish on /diagnostics too):
    {topic: n}, -1 where the topic's own publisher did not report, and the missing nodes."""
    counts, missing = {}, set()
    for topic in GRAPH_TOPICS:
        if topic.publisher != EVERY_NODE and topic.publisher not in finals:
            counts[topic.name] = -1
            missing.add(topic.publisher)
        else:
            counts[topic.name] = sum(int(r.get(PUBLISHED + topic.name, 0)) for r in finals.values())
    return counts, sorted(missing)
