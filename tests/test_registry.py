"""One registry per role (quad_msgs_py.registry): every implementation is found without a list of
them, a controller in one file of a team's own flies offline and through the graph, bit for bit."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import CONFIG, ROOT
from quad_msgs_py.jit import Fields, Packed, kernel
from quad_mrac.attitude_controller_template import ATTITUDE_CONTROLLERS
from quad_mrac.position_controller_template import POSITION_CONTROLLERS
from quad_msgs_py.registry import Registry
from quad_sim.plant_effect_template import PLANT_EFFECTS
from quad_mrac.trajectory_template import TRAJECTORIES

PLUGINS = ROOT / "tests" / "plugins"  # dummy_pd.py and the entry point that names it


def with_plugin() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, (str(PLUGINS), os.environ.get("PYTHONPATH")))))


def run(script: str, *args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / script), *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=900)


def test_every_implementation_is_found_without_a_list_of_them():
    assert list(POSITION_CONTROLLERS) == ["baseline", "case1", "case2", "indi", "l1_se3", "pid", "pid_nn", "se3"]
    assert list(ATTITUDE_CONTROLLERS) == ["indi", "l1_se3", "mrac_nn", "pid", "relaxed_hover", "se3"]
    # ours (a test's own instrument, such as test_indi's rope, registers beside them in its process)
    assert [e for e in PLANT_EFFECTS if PLANT_EFFECTS[e].__module__.startswith("quad_sim.")] == ["none"]
    assert {"figure_eight", "hover", "step"} <= set(TRAJECTORIES)
    assert all(POSITION_CONTROLLERS[mode].mode == mode for mode in POSITION_CONTROLLERS)


def test_the_nn_modes_are_the_controllers_that_say_so():
    assert [m for m in POSITION_CONTROLLERS if POSITION_CONTROLLERS[m].uses_nn] == ["case1", "case2", "pid_nn"]


def test_a_mode_defined_twice_is_refused_naming_both_classes():
    reg = Registry("thing", "mode", "quad_msgs_py.registry", "quad_mrac.no_such_group")
    first, second = type("A", (), {"mode": "x"}), type("B", (), {"mode": "x"})
    reg.admit(first)
    with pytest.raises(ValueError, match=r"thing mode 'x' is defined twice: .*A and .*B"):
        reg.admit(second)


def test_workspace_fields_are_laid_out_in_the_order_they_were_named():
    f = Fields()
    a, b = f.field("a"), f.field("b")
    ws = f.workspace({"b": ((2, 2), np.eye(2)), "a": ((3,), np.arange(3.0))})
    assert (a, b) == (0, 1)
    assert ws.layout[a].tolist() == [0, 1, 3] and ws.layout[b].tolist() == [3, 2, 2]
    assert ws.buf.tolist() == [0.0, 1.0, 2.0, 1.0, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="do not match"):
        f.workspace({"a": ((3,), None)})
    with pytest.raises(ValueError, match="declared twice"):
        f.field("a")


def test_packed_parts_are_laid_out_in_order_and_a_kernel_reads_them_by_name():
    layout = Packed()
    scale, wind, ring = layout.index("scale"), layout.part("wind", 3), None
    ring = layout.tail("ring")
    assert (scale, wind, ring, layout.size) == (0, slice(1, 4), 4, 4)

    @kernel
    def scaled_wind(buf, out):
        out[:] = buf[scale] * buf[wind]
        return buf[ring:].sum()

    out = np.zeros(3)
    assert scaled_wind(np.array([2.0, 1.0, 2.0, 3.0, 10.0, 20.0]), out) == 30.0 and out.tolist() == [2.0, 4.0, 6.0]
    with pytest.raises(ValueError, match="after the part of per-run size"):
        layout.part("late", 1)
    with pytest.raises(ValueError, match="declared twice"):
        _twice()


def _twice() -> None:
    layout = Packed()
    layout.index("a")
    layout.index("a")


def test_an_unknown_mode_is_refused_with_the_installed_modes():
    bad = run("simulate.py", "--config", str(CONFIG), "--set", "position_controller.mode=dummy_pd", "--duration", "0.1",
              "--quiet", "--out", "/nonexistent-never-written")
    assert bad.returncode == 2 and "allowed: baseline | case1 | case2 | indi | l1_se3 | pid | pid_nn | se3" in bad.stderr
    bad = run("simulate.py", "--config", str(CONFIG), "--set", "position_controller.mode=fuzzy", "--duration", "0.1",
              "--quiet", "--out", "/nonexistent-never-written", env=with_plugin())
    assert bad.returncode == 2 and "allowed: baseline | case1 | case2 | dummy_pd | indi | l1_se3 | pid | pid_nn | se3" in bad.stderr


@pytest.mark.slow
@pytest.mark.parametrize("layout", [("--composed",), ()], ids=["composed", "processes"])
def test_a_controller_in_one_file_of_its_own_flies_offline_and_through_the_graph_alike(tmp_path, layout):
    mode = ("--set", "position_controller.mode=dummy_pd", "--duration", "2")
    offline = run("simulate.py", "--config", str(CONFIG), *mode, "--quiet", "--out", str(tmp_path / "offline"),
                  env=with_plugin())
    assert offline.returncode == 0, offline.stderr[-2000:]
    graph = run("launch.py", "--config", str(CONFIG), *mode, *layout, "--check-offline", "--out",
                str(tmp_path / "graph"), env=with_plugin())
    assert graph.returncode == 0, graph.stderr[-3000:]  # --check-offline: every signal equal, bit for bit
    off, on = (json.loads((tmp_path / d / "metrics.json").read_text()) for d in ("offline", "graph"))
    assert on["position_mode"] == off["position_mode"] == "dummy_pd" and on["status"] == off["status"] == "done"
    assert {k: v for k, v in on.items() if k.endswith("_ise")} == {k: v for k, v in off.items() if k.endswith("_ise")}


NUMPY_PD = '''"""A position controller as control researchers write one: a plain numpy step, no numba."""
import numpy as np

from quad_mrac.controller_workspace import HEAD, OUT, head_specs
from quad_mrac.position_controller_template import PositionController
from quad_msgs_py.jit import Fields

FIELDS = Fields(HEAD)


def rotation(roll, pitch, yaw):
    """Body to world, Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
                     [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
                     [-sp, sr * cp, cr * cp]])


def numpy_pd_step(state, reference, buf, layout):
    """u = a_d + 10 (v_d - v) + 25 (p_d - p) + g e_z, with v = R V^b."""
    velocity = rotation(*state[3:6]) @ state[6:9]
    start, rows, cols = layout[OUT]
    u = reference[7:10] + 10.0 * (reference[4:7] - velocity) + 25.0 * (reference[0:3] - state[0:3])
    buf[start:start + rows * cols] = u + np.array([0.0, 0.0, 9.81])


class NumpyPd(PositionController):
    mode = "numpy_pd"

    def build(self):
        return numpy_pd_step, FIELDS.workspace(head_specs())
'''


def numpy_plugin(root) -> dict:
    """A team's package with the numpy controller above, installed as test_registry's plugin is."""
    root.mkdir()
    (root / "numpy_pd.py").write_text(NUMPY_PD)
    info = root / "numpy_pd-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: numpy_pd\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[quad_mrac.position_controllers]\nnumpy_pd = numpy_pd\n")
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, (str(root), os.environ.get("PYTHONPATH")))))


@pytest.mark.slow
def test_a_numpy_controller_flies_offline_as_python_and_through_the_graph_with_the_same_numbers(tmp_path):
    env = numpy_plugin(tmp_path / "team")
    mode = ("--set", "position_controller.mode=numpy_pd", "--duration", "2")
    offline = run("simulate.py", "--config", str(CONFIG), *mode, "--quiet", "--out", str(tmp_path / "offline"),
                  env=env)
    assert offline.returncode == 0 and "Traceback" not in offline.stderr, offline.stderr[-2000:]
    said = [line for line in offline.stderr.splitlines() if "not compiled" in line]
    assert said == ["[offline] the position controller's step is not compiled (numba): the offline runner flies "
                    "it as Python, slower, with the same numbers"]
    metrics = json.loads((tmp_path / "offline" / "metrics.json").read_text())
    assert metrics["status"] == "done" and metrics["position_mode"] == "numpy_pd"
    graph = run("launch.py", "--config", str(CONFIG), *mode, "--composed", "--check-offline", "--out",
                str(tmp_path / "graph"), env=env)
    assert graph.returncode == 0, graph.stderr[-3000:]  # --check-offline: every signal equal, bit for bit


def test_the_python_loop_of_the_offline_runner_gives_the_compiled_loops_bits():
    """The fallback is the same loop (its Python source): forced on a compiled controller, every
    signal of the run equals the compiled loop's."""
    from quad_offline import closed_loop
    from quad_run.run_config import load_run_config
    cfg = load_run_config(CONFIG, ["position_controller.mode=case1"], 0.3)
    compiled_run = closed_loop.ClosedLoop(cfg).run()
    python = closed_loop.ClosedLoop(cfg)
    python.python_steps = ["position controller"]
    python_run = python.run()
    for name, value in vars(compiled_run.series).items():
        assert np.array_equal(value, getattr(python_run.series, name)), name
    assert (python_run.status, python_run.reason) == (compiled_run.status, compiled_run.reason)


def test_a_parameter_group_named_like_a_parameter_is_refused_in_one_line():
    from dataclasses import dataclass, field

    from quad_msgs_py.parameters import ConfigError, flatten, groups, leaf_fields, spec

    @dataclass
    class Gains:
        k: float = spec(1.0, live=True)  # a gain

    @dataclass
    class Node:
        gravity: float = spec(9.81)  # g
        modes: dict = groups(lambda: {"gravity": Gains})

    with pytest.raises(ConfigError, match="the parameter group 'gravity' .* has the name of a parameter"):
        leaf_fields(Node)
    with pytest.raises(ConfigError, match="the parameter group 'gravity'"):
        flatten(Node())


def test_a_law_that_extends_a_mode_reads_that_modes_parameters_and_params_needs_a_mode_of_its_own():
    from quad_mrac.position_controllers.pid import PidPositionController
    assert POSITION_CONTROLLERS.group_of(PidPositionController) == "pid"
    assert POSITION_CONTROLLERS.group_of(type("Extended", (PidPositionController,), {})) == "pid"
    orphan = type("Orphan", (PidPositionController,), {"Params": PidPositionController.Params})
    with pytest.raises(TypeError, match="sets Params without a mode of its own"):
        POSITION_CONTROLLERS.group_of(orphan)


def test_a_trajectory_kind_with_a_live_parameter_is_refused_when_its_class_is_made():
    from dataclasses import dataclass

    from quad_msgs_py.parameters import spec
    from quad_mrac.trajectory_template import Trajectory

    @dataclass
    class Live:
        rate: float = spec(1.0, live=True)  # [1/s]

    with pytest.raises(TypeError, match="a trajectory's parameters are fixed at start; 'rate' is marked live"):
        type("LiveTrajectory", (Trajectory,), {"Params": Live, "build": lambda self: None})
