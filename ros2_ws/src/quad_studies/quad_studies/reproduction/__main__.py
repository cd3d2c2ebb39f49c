#!/usr/bin/env python3
"""Regenerate every number and figure of docs/reproduction.md from scratch.

    .venv/bin/python scripts/reproduce.py           # all runs; rewrites the doc's generated blocks
                                                    # and docs/figures/*.png (about a minute)
    .venv/bin/python scripts/reproduce.py --check   # exit 1 if a generated block would change

The doc's numbers live only between ``<!-- BEGIN reproduce:NAME -->`` and ``<!-- END reproduce:NAME -->``
markers (quad_studies.doc_blocks): this command owns those blocks, the prose around them is written
by hand. Each block is one section function (Reproduction -> markdown) of the modules of this package:
flights (the runs and the measures taken of them), tables, feasibility, results, nn, attitude, claims
and plots.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_studies.reproduction import attitude, claims, feasibility, nn, results
from quad_studies.doc_blocks import write_or_check
from quad_studies.reproduction.flights import Reproduction
from quad_studies.reproduction.plots import plot_z
from quad_run.paths import DOCS_DIR

DOC = DOCS_DIR / "reproduction.md"
FIGURES = DOCS_DIR / "figures"
SECTIONS = (
    ("experiments", results.experiment_table),
    ("feasibility", feasibility.feasibility),
    ("t1_ablations", feasibility.t1_ablations),
    ("period_sweep", feasibility.period_sweep),
    ("r1", results.case1_vs_case2),
    ("r2", results.pid_block),
    ("r3", results.pid_nn_block),
    ("fig4", nn.baseline_z_block),
    ("fig5", results.xy_block),
    ("fig6", nn.coverage_block),
    ("yaw", results.yaw_block),
    ("nn", nn.nn_block),
    ("nn_ablations", nn.nn_ablations),
    ("case2_sign", results.case2_block),
    ("attitude", attitude.attitude_block),
    ("claims", claims.claims),  # last: it reads the yaw runs
)
"""The doc's generated blocks, in the order they are built."""


def build(rep: Reproduction) -> dict[str, str]:
    """Every block of the doc (markdown by name); the figures to draw go into ``rep.figures``."""
    blocks = {name: section(rep) for name, section in SECTIONS}
    rep.figures["z_T10.png"] = lambda path: plot_z(path, rep)
    return blocks


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a generated block of the doc would change")
    ap.add_argument("--doc", type=Path, default=DOC, help="the markdown file with the generated blocks")
    ap.add_argument("--figures", type=Path, default=FIGURES, help="where the PNG figures go")
    args = ap.parse_args(argv)
    rep = Reproduction()
    blocks = build(rep)
    status = write_or_check(args.doc, blocks, "reproduce", "scripts/reproduce.py", args.check)
    if args.check:
        return status
    args.figures.mkdir(parents=True, exist_ok=True)
    for name, plot in rep.figures.items():
        plot(args.figures / name)
        print(f"{args.figures / name}: {(args.figures / name).stat().st_size / 1024:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
