"""The teardown guard of a graph process (quad_lockstep.runner.teardown_guard): a finished node
whose rclpy teardown hangs still exits, with its own code, saying so; one whose teardown also holds
the GIL writes every thread's stack and exits with its code too. Each case runs in a process of its
own, waited on until it exits; the hangs are a sleep, a regular expression that backtracks for ever
and a C sleep under the GIL."""
import subprocess
import sys

PYTHON = sys.executable


def script(body: str, code: int = 3, armed: bool = True, timeout: float = 0.2) -> list[str]:
    """A process that runs ``body`` (one line of Python) inside teardown_guard(code, armed, timeout)
    and then exits 0."""
    return [PYTHON, "-c", "import re, time\nfrom quad_lockstep.runner import teardown_guard\n"
            f"with teardown_guard({code}, armed={armed}, timeout={timeout}):\n    {body}\ntime.sleep(1.0)\n"]


def guarded(body: str, **guard) -> subprocess.CompletedProcess:
    return subprocess.run(script(body, **guard), capture_output=True, text=True, timeout=600)


def test_a_finished_nodes_teardown_that_hangs_exits_with_the_nodes_own_code_and_one_line():
    result = guarded("time.sleep(600)")
    assert result.returncode == 3, result.stderr
    (line,) = result.stderr.splitlines()
    assert line.endswith("rclpy teardown still running after 0.2 s: exiting 3 without it (every output was "
                         "complete)"), line


def test_a_teardown_hang_that_holds_the_gil_writes_every_threads_stack_and_exits_with_the_nodes_code():
    """The watchdog thread cannot run then; faulthandler's stack shows the line that hangs, and the C
    library's timer (quad_lockstep.exit_timer) ends the process with the node's own code. Two hangs
    that hold the GIL: CPython's re, and a C call made under the GIL (as rclpy's teardown spins)."""
    for hang in ("re.match(r'(a+)+$', 'a' * 64 + 'b')", "__import__('ctypes').PyDLL(None).sleep(600)"):
        result = guarded(hang)
        assert result.returncode == 3, result.stderr
        lines = result.stderr.splitlines()
        assert any("most recent call first" in x for x in lines), lines
        assert any(x.strip().startswith('File "<string>", line 4') for x in lines), lines
        assert not any("exiting 3" in x for x in lines)  # the Python watchdog never ran


def test_a_teardown_that_ends_in_time_or_a_node_that_did_not_finish_is_left_alone():
    """Past the block (1 s, five times the timeout) a cancelled guard does nothing; an unarmed one
    (a node that did not finish: its own teardown may still have a bag to close) never starts."""
    assert guarded("pass").returncode == 0
    unarmed = guarded("time.sleep(1.0)", armed=False)
    assert unarmed.returncode == 0 and unarmed.stderr == "", unarmed.stderr


def test_an_exit_timer_exits_with_its_code_under_a_held_gil_and_a_cancelled_one_never_fires():
    """quad_lockstep.exit_timer on its own: armed, it ends a C sleep made under the GIL with its code;
    cancelled, the process outlives its delay tenfold and exits as it would have."""
    timer = "from quad_lockstep.exit_timer import ExitTimer\n"
    held = subprocess.run([PYTHON, "-c", timer + "ExitTimer(0.05, 7)\n__import__('ctypes').PyDLL(None).sleep(600)\n"],
                          capture_output=True, text=True, timeout=600)
    assert held.returncode == 7, held.stderr
    cancelled = subprocess.run([PYTHON, "-c", timer + "import time\nExitTimer(0.05, 7).cancel()\ntime.sleep(0.5)\n"],
                               capture_output=True, text=True, timeout=600)
    assert cancelled.returncode == 0 and cancelled.stderr == "", cancelled.stderr
