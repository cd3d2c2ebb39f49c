#!/usr/bin/env python3
"""What a tree flies, as fingerprints: the sha256 of every offline series and every bag topic of the
article's six runs and of every preset of config/scenarios/ (its default controller).

    .venv/bin/python scripts/dev/fingerprints.py [--bags] [--only NAME ...]     # this tree: JSON on stdout
    .venv/bin/python scripts/dev/fingerprints.py --against REV [--bags]        # this tree against REV's

With ``--against`` the same runs fly in a checkout of REV (a temporary git worktree, imported
through PYTHONPATH ahead of the editable install) and the script prints every fingerprint that
differs; exit 1 if any does. A bag is flown in the composed layout (``launch.py --composed``); its
fingerprint covers each topic's CDR bytes and log times, but /diagnostics (wall-clock by design).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from other_tree import checkout, environment  # scripts/dev/ is this script's sys.path[0]

ROOT = Path(__file__).resolve().parents[2]
WALL_CLOCK_TOPICS = ("/diagnostics",)


def runs(root: Path) -> dict[str, tuple[list[Path], list[str]]]:
    """name -> (config files, --set overrides) of every run the fingerprints cover."""
    from quad_offline.experiments import EXPERIMENTS
    from quad_studies.robustness.presets import discover
    flights = {f"paper/{name}": ([root / "config" / "paper.yaml"], sets) for name, sets in EXPERIMENTS.items()}
    flights.update({f"preset/{p.name}": (list(p.files), []) for p in discover()})
    return flights


def digest(*parts: bytes) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part)
    return h.hexdigest()[:16]


def offline(files: list[Path], sets: list[str]) -> dict[str, str]:
    from quad_offline.closed_loop import ClosedLoop
    from quad_run.run_config import load_run_config
    result = ClosedLoop(load_run_config(files, sets)).run()
    series = result.series
    out = {name: digest(value.tobytes()) for name, value in vars(series).items() if hasattr(value, "tobytes")}
    out["status"] = f"{result.status}: {result.reason}"
    return out


def bag(root: Path, files: list[Path], sets: list[str], out: Path) -> dict[str, str]:
    from quad_bag.reader import BagReader
    cmd = [sys.executable, str(root / "scripts" / "launch.py"), "--composed", "--out", str(out),
           "--progress-step", "1", *[a for f in files for a in ("--config", str(f))],
           *[a for s in sets for a in ("--set", s)]]
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    bags = sorted(out.glob("**/metadata.yaml"))
    if not bags:
        return {"launch": f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"}
    topics: dict[str, hashlib._Hash] = {}
    for m in BagReader(bags[0].parent).messages():
        if m.topic not in WALL_CLOCK_TOPICS:
            h = topics.setdefault(m.topic, hashlib.sha256())
            h.update(int(m.log_time).to_bytes(8, "little"))
            h.update(bytes(m.data))
    return {topic: h.hexdigest()[:16] for topic, h in sorted(topics.items())}


def fingerprints(root: Path, with_bags: bool, only: list[str]) -> dict[str, dict[str, str]]:
    result = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, (files, sets)) in enumerate(runs(root).items()):
            if only and name not in only:
                continue
            print(f"[fingerprints] {root.name}: {name}", file=sys.stderr, flush=True)
            result[f"offline {name}"] = offline(files, sets)
            if with_bags:
                result[f"bag {name}"] = bag(root, files, sets, Path(tmp) / str(i))
    return result


def in_tree(root: Path, args: list[str]) -> dict[str, dict[str, str]]:
    """This script's fingerprints of the tree at ``root``, its packages ahead of the installed ones."""
    proc = subprocess.run([sys.executable, __file__, "--root", str(root), *args], env=environment(root),
                          stdout=subprocess.PIPE, text=True, check=True)
    return json.loads(proc.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", metavar="REV", help="compare with the tree at this git revision")
    ap.add_argument("--bags", action="store_true", help="also fly each run through the graph (composed)")
    ap.add_argument("--only", action="append", default=[], metavar="NAME", help="one run (e.g. preset/gust)")
    ap.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)
    args = ap.parse_args()
    own = [*(["--bags"] if args.bags else []), *[a for n in args.only for a in ("--only", n)]]
    if args.against is None:
        json.dump(fingerprints(args.root, args.bags, args.only), sys.stdout, indent=1)
        return 0
    with checkout(args.against) as old_root:
        old = in_tree(old_root, own)
    new = in_tree(ROOT, own)
    different = [f"{run} {key}: {old.get(run, {}).get(key)} -> {new.get(run, {}).get(key)}"
                 for run in sorted(set(old) | set(new))
                 for key in sorted(set(old.get(run, {})) | set(new.get(run, {})))
                 if old.get(run, {}).get(key) != new.get(run, {}).get(key)]
    print("\n".join(different) or f"identical: {len(new)} runs, "
          f"{sum(len(v) for v in new.values())} fingerprints, against {args.against}")
    return 1 if different else 0


if __name__ == "__main__":
    sys.exit(main())
