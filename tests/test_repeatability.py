"""Two runs of one configuration give the same bag on every topic, side by side on a loaded machine.

One configuration with scheduled changes (two nodes at the same tick, so the order of their
parameter events is tested too) flies twice at once in each layout while a third process keeps a
core busy; every topic of the bags, read by rosbags (an independent reader), is compared message by
message: the CDR bytes and the log time. /diagnostics is left out by name: it carries wall-clock
values by design (progress, wall_s, the nodes' compute times). Nothing else is left out.
"""
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest
from rosbags.highlevel import AnyReader

from quad_faults.run import Run
from quad_msgs_py.topics import DIAGNOSTICS, PARAMETER_EVENTS

pytestmark = pytest.mark.slow  # starts graphs or launcher runs: not in the quick tier

WALL_TIME_BY_DESIGN = (DIAGNOSTICS.name,)
ARGS = ("--duration", "0.6", "--set-at", "0.25", "position_controller.nn.gamma_w=3",
        "--set-at", "0.25", "attitude_controller.mrac.reference_model.omega_n=20")


def topics_of(bag) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> [(log time, CDR bytes)] in the bag's order, every topic but WALL_TIME_BY_DESIGN."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([bag]) as reader:
        for con, log_time, raw in reader.messages():
            if con.topic not in WALL_TIME_BY_DESIGN:
                out.setdefault(con.topic, []).append((log_time, bytes(raw)))
    return out


def first_difference(a: dict, b: dict) -> list[str]:
    diffs = []
    for topic in sorted(set(a) | set(b)):
        x, y = a.get(topic, []), b.get(topic, [])
        if len(x) != len(y):
            diffs.append(f"{topic}: {len(x)} vs {len(y)} messages")
        elif (i := next((i for i, (p, q) in enumerate(zip(x, y)) if p != q), None)) is not None:
            diffs.append(f"{topic}: message {i} differs (log times {x[i][0]}, {y[i][0]})")
    return diffs


@pytest.fixture(scope="module")
def side_by_side(tmp_path_factory):
    """Each layout's two runs at once, beside a process that spins on one core."""
    base = tmp_path_factory.mktemp("repeat")
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        runs = {}
        for layout in ("processes", "composed"):
            pair = [Run(base / f"{layout}{i}", *ARGS, *(["--composed"] if layout == "composed" else []))
                    for i in range(2)]
            with ThreadPoolExecutor(2) as pool:
                codes = list(pool.map(lambda run: run.wait(), pair))
            assert codes == [0, 0], [run.stderr[-2000:] for run in pair]
            runs[layout] = pair
    finally:
        busy.kill()
        busy.wait()
    return {layout: [topics_of(run.out / "bag") for run in pair] for layout, pair in runs.items()}


@pytest.mark.parametrize("layout", ["processes", "composed"])
def test_two_runs_side_by_side_on_a_loaded_machine_give_the_same_bag_on_every_topic(side_by_side, layout):
    first, second = side_by_side[layout]
    assert first_difference(first, second) == []
    assert len(first["/quad/odom"]) == 600 and PARAMETER_EVENTS.name in first


def test_one_process_per_node_and_one_process_give_the_same_bag_on_every_topic(side_by_side):
    assert first_difference(side_by_side["processes"][0], side_by_side["composed"][0]) == []


def test_the_bag_holds_every_nodes_parameters_at_tick_0_and_each_change_at_its_tick(side_by_side):
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    events = [(t, store.deserialize_cdr(raw, PARAMETER_EVENTS.type))
              for t, raw in side_by_side["processes"][0][PARAMETER_EVENTS.name]]
    snapshots = [(t, e.node) for t, e in events if e.new_parameters]
    assert snapshots == [(0, f"/{n}") for n in sorted(("simulator", "trajectory_generator", "position_controller",
                                                       "flatness_converter", "attitude_controller"))]
    position = next(e for _, e in events if e.node == "/position_controller" and e.new_parameters)
    assert {p.name: p.value.double_value for p in position.new_parameters}["nn.gamma_w"] == 10.0  # as it started (config/paper_T10.yaml)
    changes = [(t, e.node, p.name) for t, e in events for p in e.changed_parameters]
    assert changes == [(250_000_000, "/attitude_controller", "mrac.reference_model.omega_n"),
                       (250_000_000, "/position_controller", "nn.gamma_w")]
