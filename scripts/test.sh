#!/usr/bin/env bash
# The test command of the README: sets up .venv/ if needed, then runs the whole suite.
# --quick: the tier for the inner loop, without the tests marked slow (graphs, launcher runs, Ray).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/bootstrap.sh"
cd "$root"
args=()
for arg in "$@"; do
  if [ "$arg" = "--quick" ]; then args+=(-m "not slow"); else args+=("$arg"); fi
done
exec "$root/.venv/bin/python" -m pytest -q --durations=15 "${args[@]}"  # the 15 slowest tests at the end: where the time goes
