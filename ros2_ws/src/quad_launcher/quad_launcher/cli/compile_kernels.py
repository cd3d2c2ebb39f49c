#!/usr/bin/env python3
"""Compile and cache the kernels once, before many processes need them.

    .venv/bin/python scripts/compile_kernels.py

Every kernel compiles on its first use and is cached on disk for the sources it was built from
(quad_msgs_py.jit). Processes that start together before that cache exists each compile the same
kernels: the six of a one-process-per-node run spend about 64 s of CPU so, where one composed
process compiles them in about 53 s. This command fills the cache in two processes, each compiling
kernels the other does not: a composed graph runs ten ticks (the plant, the config's laws, the
codecs, the composed steps) while this process compiles the offline runner's loop and flies, ten
ticks each, the laws of quad_offline.experiments.LAWS whose position and attitude controllers both
differ from the graph's; the laws that share one with it fly once it has ended, from the cache. Once it has finished for these
sources it returns at once (a mark in the cache's directory). scripts/test.sh runs it before the
suite. Exit status 0, or 1 with the failing step's last lines on stderr.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numba

import quad_msgs_py.jit  # noqa: F401  (sets numba's cache directory for these sources)
from quad_run.paths import DEFAULT_CONFIG

MARK = "compiled"  # in the cache's directory: every step below finished for its sources
TICKS = "0.01"  # [s] of simulated time each step flies: ten ticks at 1 kHz


def _flies(name: str, loop) -> bool:
    """Whether the law ``name`` flies its closed ``loop`` to the end (else one line on stderr)."""
    result = loop.run()
    if result.status != "done":
        print(f"compile_kernels: the law {name} ended {result.status}: {result.reason}", file=sys.stderr)
    return result.status == "done"


def main() -> int:
    mark = Path(numba.config.CACHE_DIR) / MARK
    if mark.exists():
        return 0
    print("[compile_kernels] compiling the kernels once for these sources (about a minute)", file=sys.stderr)
    # imported only here: the check above is all a filled cache costs
    from quad_launcher.graph import LAUNCH_COMMAND
    from quad_offline.experiments import LAWS
    from quad_run.run_config import load_run_config
    graph_cfg, *law_cfgs = (load_run_config([DEFAULT_CONFIG], [*sets, f"simulator.duration={TICKS}"])
                            for sets in ([], *LAWS.values()))
    with tempfile.TemporaryDirectory(prefix="quad_compile_") as out:
        graph = subprocess.Popen([*LAUNCH_COMMAND, "--config", str(DEFAULT_CONFIG), "--duration", TICKS,
                                  "--composed", "--out", str(Path(out) / "graph")],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            from quad_offline.closed_loop import ClosedLoop  # compiles the offline loop on import
            loops = dict(zip(LAWS, map(ClosedLoop, law_cfgs)))
            graph_loop = ClosedLoop(graph_cfg)
            shared = [name for name, loop in loops.items() if loop.position.kernel is graph_loop.position.kernel
                      or loop.attitude.kernel is graph_loop.attitude.kernel]
            for name in [name for name in loops if name not in shared]:
                if not _flies(name, loops[name]):
                    return 1
            _, err = graph.communicate()  # the graph's kernels are in the cache from here on
            for name in shared:
                if not _flies(name, loops[name]):
                    return 1
        finally:  # a law that failed (or raised) leaves no graph behind, nor writing into the removed folder
            if graph.poll() is None:
                graph.kill()
                graph.wait()
    if graph.returncode != 0:
        print(f"compile_kernels: the composed graph exited {graph.returncode}:\n{err[-2000:]}", file=sys.stderr)
        return 1
    mark.touch()
    return 0


if __name__ == "__main__":
    sys.exit(main())
