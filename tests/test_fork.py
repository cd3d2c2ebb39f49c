"""The launcher's forked children (quad_launcher.fork) run as ``python -m`` would run their module."""
from __future__ import annotations

import atexit
import json
import os
import signal
import sys
import textwrap

import pytest

from quad_launcher.fork import ForkedProcess, module_of, process_name
from quad_lockstep import early_signals

CHILD = textwrap.dedent('''
    import atexit, json, os, sys
    mode = sys.argv[1]
    if mode == "report":
        fds = sorted(int(fd) for fd in os.listdir("/proc/self/fd"))
        atexit.register(lambda: print("child exit handler", flush=True))
        print(json.dumps({"argv": sys.argv[1:], "env": os.environ.get("FORK_TEST"), "main": __name__,
                          "own_session": os.getsid(0) == os.getpid(), "fds": fds,
                          "comm": open("/proc/self/comm").read().strip(), "stdin": sys.stdin.read()}))
    elif mode == "exit":
        sys.exit(int(sys.argv[2]) if sys.argv[2].isdigit() else sys.argv[2])
    elif mode == "raise":
        raise ValueError("raised in the child")
    elif mode == "interrupt":
        raise KeyboardInterrupt
    elif mode == "kill":
        os.kill(os.getpid(), 9)
''')


@pytest.fixture
def child_module(tmp_path, monkeypatch):
    (tmp_path / "fork_test_child.py").write_text(CHILD)
    monkeypatch.syspath_prepend(str(tmp_path))  # the child inherits the importer's path
    return "fork_test_child"


def run(module: str, *args: str, env: dict[str, str] | None = None) -> tuple[int, str]:
    child = ForkedProcess("trajectory_generator", module, list(args), env or dict(os.environ))
    out = child.stdout.read()
    return child.wait(), out


def test_a_command_of_ours_is_forked_and_any_other_is_not():
    assert module_of([*early_signals.command("quad_sim.nodes.simulator_node"), "--ros-args"]) == (
        "quad_sim.nodes.simulator_node", ["--ros-args"])
    assert module_of([sys.executable, "-m", "quad_sim.nodes.simulator_node"]) is None
    assert module_of(["/usr/bin/env", "true"]) is None


def test_a_child_runs_its_module_as_main_with_its_arguments_environment_session_and_name(child_module, tmp_path):
    kept = open(tmp_path / "the launcher's file", "w")  # a descriptor the child must not inherit
    kept_fd = kept.fileno()
    atexit.register(print, "the parent's exit handler")  # nor run
    try:
        code, out = run(child_module, "report", "--ros-args", env={**os.environ, "FORK_TEST": "given"})
    finally:
        atexit.unregister(print)
        kept.close()
    report = json.loads(out.splitlines()[0])
    assert code == 0 and out.splitlines()[1:] == ["child exit handler"]
    assert report["argv"] == ["report", "--ros-args"] and report["env"] == "given" and report["main"] == "__main__"
    assert report["own_session"] and report["stdin"] == ""  # stdin is /dev/null
    assert report["comm"] == process_name("trajectory_generator") == "trajectory_gene"
    assert kept_fd > 3 and kept_fd not in report["fds"] and max(report["fds"]) <= 3  # 0-2, and listdir's own


@pytest.mark.parametrize("args, code, line", [
    (("exit", "3"), 3, None),
    (("exit", "a message"), 1, "a message"),
    (("raise",), 1, "ValueError: raised in the child"),
    (("interrupt",), -signal.SIGINT, "KeyboardInterrupt"),
    (("kill",), -signal.SIGKILL, None),
], ids=["exit-code", "exit-message", "exception", "keyboard-interrupt", "killed"])
def test_a_childs_exit_status_and_last_line_are_what_python_gives(child_module, args, code, line):
    status, out = run(child_module, *args)
    assert status == code
    assert (out.splitlines()[-1] if line else out) == (line or "")
