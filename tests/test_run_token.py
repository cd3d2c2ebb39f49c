"""The run token (quad_lockstep.run_token): only the run's participants' statuses count."""
from quad_msgs_py import codecs
from quad_lockstep.run_token import RUN, SEQ, SIG, RunToken


def status(name="simulator", phase="end", **values):
    return codecs.new_status(name, phase, values or {"status": "done"})


def test_a_signed_status_passes_once_and_everything_else_is_refused_saying_why():
    ours, theirs = RunToken("a" * 32), RunToken("b" * 32)
    check = ours.verifier()
    first, second = ours.sign(status()), ours.sign(status(ticks=5))
    assert [kv.key for kv in first.values][-3:] == [RUN, SEQ, SIG]
    assert check.problem(first) == "" and check.problem(second) == ""
    assert check.problem(first) == "replayed (seq 1 after 2)"  # an old message of ours, sent again
    assert check.problem(status()) == "not signed with the run's token"
    assert check.problem(theirs.sign(status())) == "wrong signature (not the run's token, or altered)"
    altered = ours.sign(status(ticks=7))
    altered.values[0].value = "70"
    assert check.problem(altered) == "wrong signature (not the run's token, or altered)"
    renamed = ours.sign(status())
    renamed.name = "position_controller"  # a signature binds the sender's name
    assert check.problem(renamed).startswith("wrong signature")
    assert check.problem(ours.sign(status(name="position_controller", phase="final"))) == ""  # its own counter


def test_without_a_token_nothing_is_signed_and_everything_passes():
    none = RunToken("")
    assert not none.enabled and [kv.key for kv in none.sign(status()).values] == ["status"]
    assert none.verifier().problem(RunToken("x").sign(status())) == ""


def test_a_message_of_another_run_with_the_same_token_is_refused_and_leaves_the_counter_alone():
    """The user's one token in two runs: the earlier run's messages carry its nonce, not this one's,
    so a replay of them verifies nowhere and cannot make this run's own messages look replayed."""
    earlier, this = RunToken("a" * 32, "1111"), RunToken("a" * 32, "2222")
    for _ in range(50):
        old = earlier.sign(status())  # the earlier run's counter ran far ahead
    check = this.verifier()
    assert check.problem(old) == "from another run (nonce '1111', this run's is '2222')"
    assert check.problem(this.sign(status())) == ""  # seq 1 of this run still passes
    assert [kv.key for kv in old.values][-3:] == [RUN, SEQ, SIG]
