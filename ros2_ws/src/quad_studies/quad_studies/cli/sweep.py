#!/usr/bin/env python3
"""Sweeps and Monte Carlo: every flight of a SPEC on Ray, one results row per flight (docs/sweeps.md).

    .venv/bin/python scripts/sweep.py config/sweeps/example.yaml --out runs/sweep [--workers N]
                                      [--address ADDR] [--graph [--composed]] [--dry-run]

Each flight is one offline run (quad_offline.closed_loop), or with --graph one launcher run
through the node graph (its own ROS domain, localhost only). Rows go to DIR/results.parquet and
DIR/results.csv as they arrive; running the same command again resumes (finished rows are kept,
only the missing flights run). At the end DIR/report.md with figures. A bad SPEC is one line and
exit status 2 before any flight; Ctrl-C keeps every finished row (exit 130). Exit status 1 if a
flight failed (its worker died, or the flight raised), 0 otherwise (a diverged flight is a result).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_studies.sweep.engine import Engine, EngineError
from quad_studies.sweep.flight import COMPOSED, FAILED, GRAPH, OFFLINE, FlightTask
from quad_studies.sweep.plan import plan
from quad_studies.sweep.progress import SweepProgress
from quad_offline.analysis.sweep_report import write_report
from quad_studies.sweep.spec import SpecError, SweepSpec, load_spec
from quad_offline.analysis.sweep_store import ResultStore, StoreError, read_rows, write_error

EXIT_OK, EXIT_FAILED, EXIT_CONFIG, EXIT_INTERRUPTED = 0, 1, 2, 130


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("spec", help="SPEC file (YAML; see docs/sweeps.md)")
    ap.add_argument("--out", required=True, help="sweep directory (results, report; reused to resume)")
    ap.add_argument("--workers", type=int, help="flights at once (default: every CPU of the machine or cluster)")
    ap.add_argument("--address", help="join a Ray cluster: auto, HOST:PORT or ray://HOST:PORT "
                                      "(default: an embedded Ray instance of this command's own)")
    ap.add_argument("--graph", action="store_true", help="each flight through the node graph (launcher)")
    ap.add_argument("--composed", action="store_true", help="with --graph: all nodes in one process")
    ap.add_argument("--dry-run", action="store_true", help="print the run table and its size, run nothing")
    ap.add_argument("--ray-temp-dir", help=argparse.SUPPRESS)  # tests: the embedded instance's files
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        ap.error(f"--workers {args.workers}: allowed 1 or more")
    if args.composed and not args.graph:
        ap.error("--composed goes with --graph")
    if args.graph and args.address:
        ap.error("--graph runs on this machine only (localhost discovery): it cannot go with --address")
    return args


def describe(spec: SweepSpec, engine: str, total: int) -> dict:
    return {"spec": str(spec.path), "engine": engine, "total": total, "controllers": list(spec.controllers),
            "configs": [str(c) for c in spec.configs], "grid_axes": list(spec.grid),
            "sampled_axes": list(spec.sampling.axes) if spec.sampling else [],
            "repeat_axes": [spec.repeats.param] if spec.repeats.param else []}


def print_table(tasks: list[FlightTask]) -> None:
    columns = [c for c in tasks[0].identity if c != "index"] if tasks else []
    print("\t".join(["index", *columns]))
    for task in tasks:
        print("\t".join([str(task.identity["index"]), *(str(task.identity[c]) for c in columns)]))
    print(f"{len(tasks)} flights", file=sys.stderr)


def run_sweep(tasks: list[FlightTask], store: ResultStore, engine: Engine) -> bool:
    """Run the tasks the store lacks; True if every row is there and none failed."""
    missing = set(store.missing())
    todo = [t for t in tasks if t.key in missing]
    progress = SweepProgress(len(tasks), len(tasks) - len(todo))

    def arrived(row: dict) -> None:
        store.add(row)
        if row.get("attempt"):
            progress.note(f"flight {row['index']} ({row['key']}): its worker died {row['attempt']} time(s); "
                          f"Ray ran it again (attempt {row['attempt'] + 1}), {row['status']}")
        progress.update(row["status"])
    try:
        if todo:
            engine.run(todo, arrived)
    finally:  # the live line ends, whatever stopped the flights (Ctrl-C, a full disk)
        progress.done()
    return not store.missing() and all(r["status"] != FAILED for r in store.rows.values())


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    engine_name = (COMPOSED if args.composed else GRAPH) if args.graph else OFFLINE
    out = Path(args.out)
    try:
        spec = load_spec(args.spec)
        tasks = plan(spec, engine_name, out)
    except SpecError as exc:
        print(f"sweep.py: {args.spec}: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    if args.dry_run:
        print_table(tasks)
        return EXIT_OK
    store = ResultStore(out, [t.key for t in tasks])
    kept = len(tasks) - len(store.missing())
    if kept:
        print(f"[sweep] resuming: {kept} of {len(tasks)} flights already in {out}", file=sys.stderr)
    try:
        store.describe(describe(spec, engine_name, len(tasks)))
        with Engine(args.workers, args.address, args.ray_temp_dir) as engine:
            ok = run_sweep(tasks, store, engine)
        try:
            report = write_report(out)
        except OSError as exc:
            raise write_error(out / "report.md", exc) from None
    except EngineError as exc:
        print(f"sweep.py: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except KeyboardInterrupt:
        print(f"[sweep] interrupted: {len(store.rows)} of {len(tasks)} flights kept in {out}; run the same "
              f"command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except StoreError as exc:  # the rows on disk are those of the last complete table
        print(f"sweep.py: {exc}; {len(read_rows(out))} of {len(tasks)} flights kept in {out}; make room and run "
              f"the same command again to resume", file=sys.stderr)
        return EXIT_FAILED
    print(f"[sweep] {len(store.rows)} flights in {out / 'results.parquet'}; report {report}", file=sys.stderr)
    return EXIT_OK if ok else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
