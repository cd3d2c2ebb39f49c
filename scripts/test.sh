#!/usr/bin/env bash
# The test command of the README: sets up .venv/ if needed, then runs the whole suite.
# --quick: the tier for the inner loop, without the tests marked slow (graphs, launcher runs, Ray).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/bootstrap.sh"
cd "$root"
# The bytecode of our packages and of the tests (pytest's rewritten modules) is written once and read
# by every later process: with this machine's PYTHONDONTWRITEBYTECODE, each compiled them again.
unset PYTHONDONTWRITEBYTECODE
# The kernels compiled once before the workers start, instead of by each process that starts first.
"$root/.venv/bin/python" scripts/compile_kernels.py || echo "[test] compiling ahead failed: each test compiles what it needs" >&2
args=()
for arg in "$@"; do
  if [ "$arg" = "--quick" ]; then args+=(-m "not slow"); else args+=("$arg"); fi
done
# Three worker processes, each test file on one of them (its module fixtures run once): the graph
# tests and Ray's wait on their processes more than they compute, so three at a time fill two cores.
# The files go out in the order of tests/conftest.py (the most slow tests first), not xdist's (the
# most tests first). --durations: the 15 slowest tests at the end, where the time goes.
exec "$root/.venv/bin/python" -m pytest -q -n 3 --dist loadfile --no-loadscope-reorder --durations=15 "${args[@]}"
