#!/usr/bin/env bash
# The main job of the README: sets up .venv/ if needed, flies the article's scenario (65 s, Case I,
# config/paper_T10.yaml: the printed 1 s eight is infeasible, see docs/reproduction.md) through the
# full node graph (one process per node), records the bag and writes the report.
#   bash scripts/run_paper.sh [OUT_DIR] [extra scripts/launch.py options...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/bootstrap.sh"
out="${1:-$root/runs/paper}"
shift || true
if [ -e "$out/bag" ]; then
  echo "[run_paper] $out/bag exists; remove it or pass another OUT_DIR" >&2
  exit 2
fi
"$root/.venv/bin/python" "$root/scripts/launch.py" --config "$root/config/paper_T10.yaml" \
  --out "$out" --bag "$out/bag" "$@"
"$root/.venv/bin/python" "$root/scripts/analyze.py" "$out/bag" --out "$out/report"
echo "[run_paper] bag: $out/bag  metrics: $out/metrics.json  report: $out/report"
