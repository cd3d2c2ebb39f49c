"""How a launcher run ends (quad_launcher.outcome): one table from each way to its status, exit
code and line, and the first finding in the table's order decides."""
import pytest

from quad_msgs_py.run_status import ABORTED, DIVERGED, DONE, EXIT_FAILED, EXIT_OK
from quad_launcher.outcome import WAYS, Finding, final, forced_status, verdict


def test_a_done_run_with_nothing_found_exits_0_and_any_other_final_status_exits_1():
    assert verdict([final(DONE, "t_end reached")]).exit_code() == EXIT_OK
    assert verdict([final(DIVERGED, "|z| > 50 m")]).exit_code() == EXIT_FAILED


def test_a_signal_decides_before_anything_else_and_exits_128_plus_its_number():
    found = [Finding("node_died", {"what": "node 'x'", "exit": "killed by SIGKILL"}),
             Finding("interrupted", {"signal": 2}), final(ABORTED, "interrupted by SIGINT")]
    assert verdict(found).way == "interrupted" and verdict(found).exit_code() == 130


def test_a_lossy_bag_fails_a_run_the_simulator_called_done_and_says_what_is_missing():
    found = [Finding("bag_lacks_messages", {"missing": {"/quad/odom": 3}}), final(DONE, "t_end reached")]
    assert verdict(found).exit_code() == EXIT_FAILED
    assert verdict(found).line == "WARNING: the bag lacks messages that were published: {'/quad/odom': 3}"


def test_a_death_makes_a_done_run_aborted_but_leaves_a_diverged_one_diverged():
    died = [Finding("disk_full", {"bag": "/tmp/b"})]
    assert forced_status(died, DONE) == ABORTED
    assert forced_status(died, DIVERGED) == DIVERGED
    assert forced_status([Finding("untrusted", {"rejected": 1, "intrusions": 0, "foreign": 0})], DONE) == DONE


def test_every_way_has_an_exit_code_and_a_line_its_values_fill():
    for way in WAYS.values():
        assert way.exit_code in (None, EXIT_OK, EXIT_FAILED) and way.line
    assert WAYS["done"].exit_code == EXIT_OK and [w for w, v in WAYS.items() if v.exit_code == EXIT_OK] == ["done"]


def test_a_way_not_in_the_table_is_refused():
    with pytest.raises(KeyError, match="not a way a run ends"):
        Finding("lost_in_space")
