#!/usr/bin/env bash
# Creates .venv/ in the repository root (idempotent) with the pinned dependencies and the
# ROS 2 packages of ros2_ws/src installed in editable mode, and compiles the kernels once
# (scripts/compile_kernels.py). Every other script runs with .venv/bin/python.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${PYTHON:-python3}"
stamp="$venv/.bootstrap-stamp"
want="$(cat "$root/requirements.txt" "$root"/ros2_ws/src/*/setup.py | sha256sum | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
if [ ! -x "$venv/bin/python" ]; then
  echo "[bootstrap] creating $venv with $($python --version)" >&2
  "$python" -m venv "$venv"
fi
echo "[bootstrap] installing pinned requirements and compiling the kernels (about 90 s on a fresh machine)" >&2
pip_install() {
  # This machine's pip configuration warns about absent local indexes on every package: hide those lines.
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "$@" 2>&1 \
    | { grep -v "^WARNING: Location 'file:" || true; }
  return "${PIPESTATUS[0]}"
}
# First what the kernels' compilation imports (names here, versions in requirements.txt), then the
# rest while the kernels compile: their two processes leave part of a core idle.
kernels_need='^(ros-jazzy-rclpy|ros-jazzy-common-interfaces|numpy|scipy|numba|llvmlite|PyYAML|mcap|mcap-ros2-support|zstandard|psutil|setuptools)[=[]'
pip_install --no-compile -r <(grep -E "$kernels_need" "$root/requirements.txt")
packages=()
for package in "$root"/ros2_ws/src/*/setup.py; do packages+=(-e "$(dirname "$package")"); done
# Built with the venv's setuptools (pinned in requirements.txt): an isolated build installs
# setuptools again for each package, which made this step three times as long.
pip_install --no-deps --no-build-isolation "${packages[@]}"
# Byte-compiled after the install, on every core (pip compiles file by file): this machine sets
# PYTHONDONTWRITEBYTECODE, so no process would ever write the bytecode of what it imports. A file
# that does not compile (an example in Python 2, say) is skipped, as pip skips it.
site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
{ pip_install --no-compile -r "$root/requirements.txt" && { "$venv/bin/python" -m compileall -q -j 0 "$site" >/dev/null || true; }; } &
rest=$!
"$venv/bin/python" "$root/scripts/compile_kernels.py" \
  || echo "[bootstrap] compiling the kernels ahead failed: each process compiles what it needs" >&2
wait "$rest"
echo "$want" > "$stamp"
echo "[bootstrap] ready: $venv" >&2
