"""Generated blocks of a markdown doc (ours): the text between ``<!-- BEGIN TAG:NAME -->`` and
``<!-- END TAG:NAME -->`` belongs to a script (TAG: reproduce for docs/reproduction.md, robustness
for docs/robustness.md), the prose around the blocks is written by hand; ``--check`` fails when a
block would change."""
from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Iterable, Sequence


def fmt(x: float | None, spec: str = ".3g") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def fill(doc: str, blocks: dict[str, str], tag: str) -> str:
    """``doc`` with every generated block replaced; every block must have its markers, and vice versa."""
    pattern = re.compile(rf"(<!-- BEGIN {tag}:(\w+) -->\n)(.*?)(<!-- END {tag}:\2 -->)", re.S)
    found = [m.group(2) for m in pattern.finditer(doc)]
    missing, unknown = set(blocks) - set(found), set(found) - set(blocks)
    if missing or unknown:
        raise SystemExit(f"{tag}: blocks without markers: {sorted(missing)}; markers without a block: {sorted(unknown)}")
    return pattern.sub(lambda m: m.group(1) + blocks[m.group(2)].rstrip("\n") + "\n" + m.group(4), doc)


def write_or_check(path: Path, blocks: dict[str, str], tag: str, script: str, check: bool) -> int:
    """Rewrite the blocks of ``path``; with ``check`` only compare: 1 (and a line naming ``script``)
    when a block would change, else 0."""
    doc = path.read_text()
    new = fill(doc, blocks, tag)
    if check:
        if new != doc:
            print(f"{script}: {path} is out of date; run {script}", file=sys.stderr)
            return 1
        return 0
    path.write_text(new)
    return 0
