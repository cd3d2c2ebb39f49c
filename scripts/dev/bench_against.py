#!/usr/bin/env python3
"""A benchmark of this tree against another revision, in the same run: prints ratios, asserts nothing.

    .venv/bin/python scripts/dev/bench_against.py --against REV [--rounds 3] bench_core.py [ARGS...]
    .venv/bin/python scripts/dev/bench_against.py --against REV bench_graph.py --duration 20

The benchmark script (of this tree, given by its name in scripts/) runs ``--rounds`` times in each
tree, taking turns, so a change of the machine's load hits both alike; the old tree is a checkout
of REV (scripts/dev/other_tree.py). Each run writes its numbers with ``--json``. For every number the
script prints the best of each tree (the least of a time, the most of a rate: a key ending in
``_us`` or ``_s``, or under ``us_per_tick`` / ``per_call_us``, is a time) and new / old.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from other_tree import ROOT, checkout, environment  # scripts/dev/ is this script's sys.path[0]


def leaves(doc: object, prefix: str = "") -> dict[str, float]:
    """The numbers of a JSON document by their path (``us_per_tick/case1``)."""
    if isinstance(doc, dict):
        return {k: v for key, value in doc.items() for k, v in leaves(value, f"{prefix}{key}/").items()}
    if isinstance(doc, list):
        return {k: v for i, value in enumerate(doc) for k, v in leaves(value, f"{prefix}{i}/").items()}
    return {prefix.rstrip("/"): float(doc)} if isinstance(doc, (int, float)) and not isinstance(doc, bool) else {}


def is_time(key: str) -> bool:
    return key.startswith(("us_per_tick/", "per_call_us/")) or key.endswith(("_us", "_s"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", required=True, metavar="REV", help="the other tree's git revision")
    ap.add_argument("--rounds", type=int, default=3, help="runs of the benchmark in each tree")
    ap.add_argument("benchmark", help="a script of scripts/ that takes --json FILE")
    ap.add_argument("args", nargs=argparse.REMAINDER, help="the benchmark's own arguments")
    args = ap.parse_args()
    script = ROOT / "scripts" / args.benchmark
    if not script.is_file():
        print(f"bench_against.py: no benchmark {script}", file=sys.stderr)
        return 2
    best: dict[str, dict[str, float]] = {"old": {}, "new": {}}
    with checkout(args.against) as old_root, tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.rounds):
            for tree, root in (("old", old_root), ("new", ROOT)):
                out = Path(tmp) / f"{tree}{round_}.json"
                print(f"[bench_against] round {round_ + 1}/{args.rounds}: {tree} tree", file=sys.stderr, flush=True)
                subprocess.run([sys.executable, str(script), *args.args, "--json", str(out)], env=environment(root),
                               stdout=subprocess.DEVNULL, check=True)
                for key, value in leaves(json.loads(out.read_text())).items():
                    pick = min if is_time(key) else max
                    best[tree][key] = pick(best[tree].get(key, value), value)
    print(f"{args.benchmark} {' '.join(args.args)}: best of {args.rounds} per tree, new = this tree, "
          f"old = {args.against}")
    print(f"{'number':48s} {'old':>12s} {'new':>12s} {'new/old':>8s}")
    for key in sorted(set(best["old"]) & set(best["new"])):
        old, new = best["old"][key], best["new"][key]
        ratio = f"{new / old:8.3f}" if old else "       -"
        print(f"{key:48s} {old:12.4g} {new:12.4g} {ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
