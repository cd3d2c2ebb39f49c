"""The sweep's engine: Ray, embedded on this machine or a cluster at an address (ours).

Without an address, ``ray.init`` starts a local instance of its own (never another user's: address
"local") with N CPUs, no dashboard and a small object store (the rows are a few hundred bytes), and
it is shut down at the end. With an address (``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``) the
driver joins that cluster and sends the project's five packages as the job's runtime environment
(``py_modules``), so the cluster's workers run this checkout's code; an address where nothing
answers is one line at once (a bounded TCP probe before ray.init). ``auto`` is $RAY_ADDRESS or the
cluster the last ``ray start`` on this machine recorded (TEMP_DIR/ray_current_cluster), resolved here:
Ray's own fallback for ``auto`` (join any Ray process found running) would join another user's
embedded instance on a shared machine. Tasks are submitted in the run table's order, at most
``limit`` in flight; a task whose worker dies is retried by Ray (``max_retries``), and one that
still fails is a ``failed`` row.
"""
from __future__ import annotations

import importlib
import logging
import os
import socket
import sys
from pathlib import Path
from typing import Callable, Iterable

from quad_studies.sweep.flight import COMPOSED, GRAPH, FlightTask, failed_row, run_flight

PACKAGES = ("quad_msgs_py", "quad_lockstep", "quad_sim", "quad_mrac", "quad_bag", "quad_run", "quad_offline",
            "quad_launcher", "quad_studies")
OBJECT_STORE_BYTES = 80 * 1024 * 1024  # Ray's minimum is 75 MiB; rows are tiny
TASK_RETRIES = 2  # Ray re-runs a task whose worker process died this many times
GRAPH_CPUS = 2  # a graph run (six processes in lockstep) keeps about two cores busy
CLIENT_TRIES = 3  # Ray Client connections the head refused at its start, in all (see _init)

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report leaves the machine


class EngineError(RuntimeError):
    """Ray could not start or join a cluster: one line."""


def _probe(address: str) -> None:
    """A TCP connection to HOST:PORT (bounded), so an address where nothing listens is refused at once."""
    hostport = address.removeprefix("ray://")
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise EngineError(f"--address {address}: expected auto, HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as exc:
        raise EngineError(f"--address {address}: no Ray cluster answers there ({exc.strerror or exc}); "
                          f"start one with 'ray start --head' or leave out --address") from None


def resolve_auto(temp_dir: str | None) -> str:
    """The address ``--address auto`` means: $RAY_ADDRESS, else the one ``ray start`` recorded."""
    from ray._common.utils import get_ray_address_file
    if os.environ.get("RAY_ADDRESS"):
        return os.environ["RAY_ADDRESS"]
    record = Path(get_ray_address_file(temp_dir))
    if not record.is_file() or not record.read_text().strip():
        raise EngineError(f"--address auto: no RAY_ADDRESS and no cluster recorded by 'ray start' ({record}); "
                          f"start one with 'ray start --head' or give HOST:PORT")
    return record.read_text().strip()


def package_dirs() -> list[str]:
    """The directories of the project's packages (sent to a cluster as py_modules)."""
    return [str(Path(importlib.import_module(name).__file__).parent) for name in PACKAGES]


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _init(**kwargs) -> None:
    """ray.init (in the main thread: Ray starts its processes from there), its failure one line.
    Through Ray Client (``ray://``) a connection the head refused at its start (``Initialization
    failure from server``: the head's proxy could not start this job's client server) is tried
    again, CLIENT_TRIES times in all, each on a new server (docs/sweeps.md: 2 of 5 local-cluster
    tests here beside the fault tests, the head's side; the next connection got a new server and succeeded)."""
    import ray
    where = kwargs["address"]
    tries = CLIENT_TRIES if where.startswith("ray://") else 1
    for attempt in range(1, tries + 1):
        try:
            ray.init(**kwargs)
            return
        except ConnectionAbortedError as exc:  # Ray Client's refused initialisation
            if attempt == tries:
                raise EngineError(f"Ray at {where}: {_first_line(exc)} (tried {tries} times)") from None
            print(f"[ray] {where}: {_first_line(exc).rstrip(':')}; connecting again ({attempt + 1} of {tries})",
                  file=sys.stderr, flush=True)
            ray.shutdown()
        except Exception as exc:
            raise EngineError(f"Ray {'could not start' if where == 'local' else 'at ' + where}: "
                              f"{_first_line(exc)}") from None


class Engine:
    """``with Engine(workers, address) as e: e.run(tasks, on_row)``."""

    def __init__(self, workers: int | None, address: str | None, temp_dir: str | None = None) -> None:
        self.workers, self.address, self.temp_dir = workers, address, temp_dir
        self.cpus = 0

    def __enter__(self) -> "Engine":
        import ray
        common = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING,
                      configure_logging=True)
        if self.address is None:
            # Ray nices its workers to 15: on a shared machine every other process would come first.
            # The flights run at the priority of the command that started them, as simulate.py does.
            os.environ.setdefault("RAY_worker_niceness", "0")
            self.cpus = self.workers or os.cpu_count() or 1
            _init(address="local", num_cpus=self.cpus, object_store_memory=OBJECT_STORE_BYTES,
                  **({"_temp_dir": self.temp_dir} if self.temp_dir else {}), **common)
        else:
            address = resolve_auto(self.temp_dir) if self.address == "auto" else self.address
            _probe(address)
            runtime_env = {"py_modules": package_dirs(), "excludes": ["__pycache__", "*.pyc"]}
            common.pop("include_dashboard")
            _init(address=address, runtime_env=runtime_env, **({"_temp_dir": self.temp_dir} if self.temp_dir else {}),
                  **common)
            self.cpus = int(ray.cluster_resources().get("CPU", 1))
        return self

    def __exit__(self, *exc) -> None:
        import ray
        ray.shutdown()

    def limit(self, engine: str) -> int:
        """Flights running at once: --workers (default every CPU); graph runs: what this machine holds."""
        limit = min(self.workers or self.cpus, self.cpus)
        if engine in (GRAPH, COMPOSED):
            limit = min(limit, max(1, (os.cpu_count() or 1) // GRAPH_CPUS))
        return max(1, limit)

    def window(self, engine: str) -> int:
        """Tasks submitted at once. When Ray's CPUs already bound the flights running (offline, every
        CPU used), one more task per CPU waits in Ray's queue, so a worker starts its next flight
        without waiting for the driver; otherwise the window is the limit itself."""
        limit = self.limit(engine)
        return 2 * limit if engine not in (GRAPH, COMPOSED) and limit >= self.cpus else limit

    def run(self, tasks: Iterable[FlightTask], on_row: Callable[[dict], None]) -> None:
        """Run every task; ``on_row(row)`` in the driver as each flight finishes (any order)."""
        import ray
        from ray.exceptions import RayError
        remote = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(run_flight)
        queue = list(tasks)
        pending: dict = {}
        window = self.window(queue[0].engine) if queue else 1
        # On Ctrl-C the tasks still pending are left to ray.shutdown() (__exit__), which ends the
        # job and its workers: force-cancelling them here races with their replies (Ray 2.61 aborts
        # the driver on "Tried to complete task that was not pending").
        while queue or pending:
            while queue and len(pending) < window:
                task = queue.pop(0)
                pending[remote.remote(task)] = task
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                task = pending.pop(ref)
                try:
                    row = ray.get(ref)
                except RayError as exc:  # the worker died, after TASK_RETRIES retries
                    row = failed_row(task, f"{type(exc).__name__}: {exc}")
                on_row(row)
