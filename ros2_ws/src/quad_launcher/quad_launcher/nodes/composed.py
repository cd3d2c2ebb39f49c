#!/usr/bin/env python3
"""The one-process layout (``launch.py --composed``): every node of the graph, and the recorder with
``--recorder``, in this process on one rclpy EventsExecutor (but the ``--external=NAME`` nodes,
which join from elsewhere). Same parameters file, same node classes as the one-process-per-node
layout; the graph's messages go from node to node in-process (quad_lockstep.local_bus), and
on DDS only to subscriptions outside the process (an external node's included). Exit code: the
simulator's (0 done, 1 diverged, 3 aborted), 2 for an invalid parameter.

    .venv/bin/python -m quad_launcher.nodes.composed [--recorder] [--external=NAME ...] --ros-args --params-file FILE -p use_sim_time:=true
"""
from __future__ import annotations

import sys

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from quad_launcher.graph import NODE_MODULES, node_class
from quad_lockstep import local_bus
from quad_lockstep.sim_clock import share_clock
from quad_lockstep.local_bus import LocalBus
from quad_lockstep.runner import StopSignals, flush, spin_until_finished
from quad_msgs_py.parameters import ConfigError, ParameterError
from quad_msgs_py.run_status import EXIT_CONFIG
from quad_msgs_py.topics import SIMULATOR


def main() -> int:
    own = sys.argv[1:sys.argv.index("--ros-args") if "--ros-args" in sys.argv else None]
    with_recorder = "--recorder" in own
    names = [n for n in NODE_MODULES if f"--external={n}" not in own]
    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    try:
        local_bus.install(LocalBus(names))  # an external node's topics come on DDS
        try:
            nodes = [node_class(name)() for name in names]
            if with_recorder:
                from quad_bag.nodes.recorder_node import WALL_TIME, create_recorder
                nodes.append(create_recorder(parameter_overrides=WALL_TIME))
        except (ParameterError, ConfigError) as exc:
            print(str(exc), file=sys.stderr)
            return EXIT_CONFIG
        share_clock(nodes)
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        interrupted = spin_until_finished(executor, nodes, stop, grace=10.0)
        simulator = nodes[names.index(SIMULATOR)] if SIMULATOR in names else None
        flush(nodes, complete=not interrupted and all(getattr(n, "run_completed", True) for n in nodes),
              executor=executor)
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        return (simulator.exit_code if simulator else max(n.exit_code for n in nodes)) or interrupted
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
