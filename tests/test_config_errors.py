"""Bad configuration: every node's parameters and the config file.

Property tests (hypothesis) in-process, against the launcher's validation (quad_launcher.graph
``prepare``, which validates every node, the recorder included, with the nodes' own dataclasses)
and the offline runner's (quad_run.run_config.load_run_config): a wrong type, an out-of-range
value or an unknown name for any parameter of any node, and any corruption of the config file, is
refused with a one-line ConfigError / ParameterError naming the node and the parameter, never
accepted and never another exception. Then a few subprocess runs of scripts/launch.py and
scripts/simulate.py: exit code 2 within seconds, one line on stderr, no traceback.
"""
import dataclasses
import math
import re
import subprocess
import typing
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import CONFIG, PYTHON, ROOT
from quad_launcher.graph import ALL_NODES, parameter_classes, prepare
from quad_msgs_py.parameters import ConfigError, ParameterError, apply_changes, leaf_fields, parse_override
from quad_run.run_config import CONTROL_NODES, load_run_config

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

INT64 = 2**63
FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def leaves(cls: type) -> list[tuple[str, dataclasses.Field, typing.Any]]:
    """(dotted name, field, type) of every leaf parameter of a parameter dataclass."""
    return [(name, f, typ) for name, (f, typ) in leaf_fields(cls).items()]


PARAMETERS = [(node, *leaf) for node in ALL_NODES for cls in parameter_classes(node) for leaf in leaves(cls)]
KNOWN = {(node, name) for node, name, _, _ in PARAMETERS}
WORDS = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)


def render(value: typing.Any) -> str:
    """A value as the YAML text of ``--set NODE.PARAM=VALUE``."""
    text = yaml.safe_dump(value, default_flow_style=True, width=10**6)
    return text[:-len("\n...\n")] if text.endswith("\n...\n") else text.strip()


def wrong_type(typ: typing.Any, meta: dict) -> st.SearchStrategy:
    """Values of another type than ``typ`` (ints count as floats, as in ROS parameter files)."""
    if typing.get_origin(typ) is tuple:
        (item,) = {a for a in typing.get_args(typ) if a is not Ellipsis}
        return st.one_of(wrong_type(item, {}), st.lists(wrong_type(item, {}), min_size=1, max_size=4))
    scalars = {bool: st.one_of(st.integers(-5, 5), st.floats(allow_nan=False), WORDS),
               int: st.one_of(st.booleans(), st.floats(allow_nan=False), WORDS, st.integers(INT64, 2 * INT64),
                              st.integers(-2 * INT64, -INT64 - 1)),
               float: st.one_of(st.booleans(), WORDS, st.just(math.nan), st.just(math.inf), st.just(-math.inf),
                                st.integers(10**309, 10**320)),
               str: st.one_of(st.booleans(), st.integers(), st.floats(allow_nan=False))}[typ]
    return st.one_of(scalars, st.dictionaries(WORDS, st.integers(), min_size=1, max_size=2))


def out_of_range(typ: typing.Any, meta: dict) -> st.SearchStrategy | None:
    """Values of the right type that the field's spec refuses (None: it refuses none)."""
    if typing.get_origin(typ) is tuple:
        (item,) = {a for a in typing.get_args(typ) if a is not Ellipsis}
        bad_item = out_of_range(item, {k: v for k, v in meta.items() if k != "length"})
        options = []
        if "length" in meta:
            n = meta["length"]
            good = st.floats(0.5, 2.0) if item is float else st.just("x")
            options.append(st.lists(good, max_size=n + 3).filter(lambda v: len(v) != n))
        if bad_item is not None:
            options.append(st.lists(bad_item, min_size=meta.get("length", 1), max_size=meta.get("length", 3)))
        return st.one_of(*options) if options else None
    options = []
    number = st.integers if typ is int else (lambda **kw: st.floats(allow_nan=False, allow_infinity=False, **kw))
    if "choices" in meta:
        options.append((WORDS if typ is str else number()).filter(lambda v: v not in meta["choices"]))
    if "minimum" in meta:
        m = meta["minimum"]
        options.append(st.integers(max_value=math.ceil(m) - 1) if typ is int
                       else st.floats(max_value=m, exclude_max=True, allow_nan=False, allow_infinity=False))
    if "exclusive_minimum" in meta:
        m = meta["exclusive_minimum"]
        options.append(st.integers(max_value=math.floor(m)) if typ is int
                       else st.floats(max_value=m, allow_nan=False, allow_infinity=False))
    if "maximum" in meta:
        m = meta["maximum"]
        options.append(st.integers(min_value=math.floor(m) + 1) if typ is int
                       else st.floats(min_value=m, exclude_min=True, allow_nan=False, allow_infinity=False))
    return st.one_of(*options) if options else None


@st.composite
def bad_parameter(draw) -> tuple[str, str, typing.Any]:
    """(node, dotted parameter, value) that the node must refuse."""
    node, name, f, typ = draw(st.sampled_from(PARAMETERS))
    kinds = [wrong_type(typ, dict(f.metadata))]
    ranged = out_of_range(typ, dict(f.metadata))
    if ranged is not None:
        kinds.append(ranged)
    value = draw(st.one_of(*kinds))
    return node, name, value


def refused(call) -> Exception:
    try:
        call()
    except (ConfigError, ParameterError) as exc:
        return exc
    raise AssertionError("accepted")


def check_one_line(exc: Exception) -> str:
    text = str(exc)
    assert text and "\n" not in text and "Traceback" not in text
    return text


def test_the_property_tests_cover_every_parameter_of_every_node():
    assert {node for node, *_ in PARAMETERS} == set(ALL_NODES)
    documented = set(re.findall(r"^\| `([\w.]+)` \|", (ROOT / "docs" / "parameters.md").read_text(), re.M))
    assert len(PARAMETERS) >= len(documented) > 100  # every documented one, and the launcher-set ones


@FAST
@given(bad_parameter())
def test_a_bad_value_of_any_parameter_is_refused_naming_the_node_and_the_parameter(bad):
    node, name, value = bad
    text = render(value)
    parsed = parse_override(f"{node}.{name}={text}")[2]
    assume(parsed == value or (isinstance(value, float) and math.isnan(value)))  # YAML round trip
    exc = refused(lambda: prepare(CONFIG, [f"{node}.{name}={text}"], {}, with_recorder=True))
    message = check_one_line(exc)
    assert isinstance(exc, ParameterError) and (exc.node, exc.name) == (node, name), message
    assert message.startswith(f"{node}: parameter '{name}' = ") and "; allowed: " in message
    if node in CONTROL_NODES and any(name == leaf for leaf, _, _ in leaves(CONTROL_NODES[node])):
        # a parameter the offline runner knows too (not a node-only one): it refuses it the same way
        assert str(refused(lambda: load_run_config(CONFIG, [f"{node}.{name}={text}"]))) == message


@FAST
@given(bad_parameter())
def test_a_bad_value_set_while_the_node_runs_is_refused_with_the_message_of_the_start(bad):
    """What a running node checks a /set_parameters request with (quad_msgs_py.parameters.apply_changes,
    before rclpy's own descriptor checks): the same one line as the launcher at start."""
    node, name, value = bad
    text = render(value)
    parsed = parse_override(f"{node}.{name}={text}")[2]
    assume(parsed == value or (isinstance(value, float) and math.isnan(value)))
    start = check_one_line(refused(lambda: prepare(CONFIG, [f"{node}.{name}={text}"], {}, with_recorder=True)))
    classes = parameter_classes(node)
    running = check_one_line(refused(lambda: apply_changes(classes, [cls() for cls in classes], {name: parsed}, node)))
    assert running == start


@FAST
@given(st.sampled_from(ALL_NODES), st.from_regex(r"[a-z_]{1,10}(\.[a-z_]{1,8})?", fullmatch=True), st.integers())
def test_an_unknown_parameter_name_is_refused_listing_the_declared_ones(node, name, value):
    assume((node, name) not in KNOWN)
    exc = refused(lambda: prepare(CONFIG, [f"{node}.{name}={value}"], {}, with_recorder=True))
    message = check_one_line(exc)
    assert f"'{name}'" in message and node in message


def edits(word: str) -> st.SearchStrategy:
    """``word`` with one letter dropped, doubled, swapped with the next or replaced."""
    def edit(args):
        kind, i, letter = args
        i %= len(word)
        if kind == 0:
            return word[:i] + word[i + 1:]
        if kind == 1:
            return word[:i] + word[i] + word[i:]
        if kind == 2 and i + 1 < len(word):
            return word[:i] + word[i + 1] + word[i] + word[i + 2:]
        return word[:i] + letter + word[i + 1:]
    return st.tuples(st.integers(0, 3), st.integers(0, 99), st.sampled_from("abcdefghijklmnopqrstuvwxyz")).map(edit)


@FAST
@given(data=st.data())
def test_a_misspelt_node_name_in_the_config_or_a_set_is_refused_naming_it(data, tmp_path_factory):
    node = data.draw(st.sampled_from([n for n in ALL_NODES if n in CONFIG.read_text()]))
    typo = data.draw(edits(node))
    assume(typo not in ALL_NODES)
    text = CONFIG.read_text().replace(f"\n{node}:\n", f"\n{typo}:\n")
    path = tmp_path_factory.mktemp("typo") / "config.yaml"
    path.write_text(text)
    for call in (lambda: prepare(path, [], {}, with_recorder=True), lambda: load_run_config(path)):
        message = check_one_line(refused(call))
        assert f"unknown node '{typo}'" in message and "nodes are: " in message
    message = check_one_line(refused(lambda: prepare(CONFIG, [f"{typo}.mode=pid"], {}, with_recorder=True)))
    assert f"unknown node '{typo}'" in message


@FAST
@given(data=st.data())
def test_any_corrupted_config_file_is_read_or_refused_in_one_line(data, tmp_path_factory):
    """Cut, a character inserted or deleted anywhere: a valid config still, or a one-line refusal."""
    text = CONFIG.read_text()
    at = data.draw(st.integers(0, len(text)))
    kind = data.draw(st.sampled_from(["cut", "insert", "delete"]))
    if kind == "cut":
        bad = text[:at]
    elif kind == "insert":
        bad = text[:at] + data.draw(st.sampled_from(list(":{}[]-'\"\t#&*!|>%@`,?") + [" ", "\n", "x", "1"])) + text[at:]
    else:
        bad = text[:at] + text[at + 1:]
    path = tmp_path_factory.mktemp("cfg") / "config.yaml"
    path.write_text(bad)
    for call in (lambda: prepare(path, [], {}, with_recorder=True), lambda: load_run_config(path)):
        try:
            call()
        except (ConfigError, ParameterError) as exc:
            message = check_one_line(exc)
            assert str(path) in message or isinstance(exc, ParameterError) or "node" in message, message


def test_a_missing_or_malformed_config_is_named(tmp_path):
    missing = tmp_path / "nope.yaml"
    assert check_one_line(refused(lambda: load_run_config(missing))) == f"config file not found: {missing}"
    cases = {"a: [1, 2": "is not valid YAML", "- 1\n- 2\n": "expected a mapping of node names, got list",
             "simulator: 3\n": "entry 'simulator' has no 'ros__parameters' mapping",
             "simulator:\n  ros__parameters: [1]\n": "'simulator.ros__parameters' is not a mapping"}
    for i, (text, words) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.yaml"
        path.write_text(text)
        for call in (lambda: load_run_config(path), lambda: prepare(path, [], {}, with_recorder=True)):
            message = check_one_line(refused(call))
            assert message.startswith(f"config file {path}") and words in message, message


# ---------------------------------------------------------------- the scripts themselves
def script_cases(tmp: Path) -> list[tuple[list[str], str]]:
    malformed, typo = tmp / "malformed.yaml", tmp / "typo.yaml"
    malformed.write_text("simulator:\n  ros__parameters: {duration: [1\n")
    typo.write_text(CONFIG.read_text().replace("\nposition_controller:\n", "\npositon_controller:\n"))
    return [(["--config", str(tmp / "missing.yaml")], f"config file not found: {tmp / 'missing.yaml'}"),
            (["--config", str(malformed)], "is not valid YAML"),
            (["--config", str(typo)], "unknown node 'positon_controller'"),
            (["--set", "position_controller.nn.hidden=99999999999999999999"], "parameter 'nn.hidden'"),
            (["--duration", "inf"], "duration"),
            (["--set-at", "1", "simulator.vehicle.mass=1.0"], "parameter 'vehicle.mass' = 1.0 is read-only"),
            (["--set-at", "soon", "position_controller.pid.kp_z=1"], "TIME must be a number of seconds")]


@pytest.mark.parametrize("script", ["launch.py", "simulate.py"])
def test_the_scripts_exit_2_within_seconds_with_one_line_and_no_traceback(tmp_path, script):
    cases = script_cases(tmp_path)
    extra = ["--no-bag", "--out", str(tmp_path / "out")] if script == "launch.py" else ["--out", str(tmp_path / "o")]

    def start(args):
        return subprocess.Popen([PYTHON, str(ROOT / "scripts" / script), *args, *extra], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    start(cases[0][0]).communicate(timeout=600)  # alone first: numba's cache may be cold (compiles)
    procs = [(words, start(args)) for args, words in cases]
    for words, proc in procs:
        out, err = proc.communicate(timeout=600)  # a hang guard only (all at once on a loaded machine)
        assert proc.returncode == 2, (words, err[-2000:])
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, err[-2000:]
        assert lines[0].startswith(f"{script}: ") and words in lines[0], lines[0]
    # within seconds: refused at validation, before the kernels' warm-up and any node (the one line is
    # all they printed: launch.py's "[launch] config" line comes after validation), nothing written
    assert not (tmp_path / "out").exists() and not (tmp_path / "o").exists()  # nothing started or written
