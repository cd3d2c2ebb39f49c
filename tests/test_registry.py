"""One registry per role (quad_mrac.registry): every implementation is found without a list of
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
from quad_mrac.registry import Registry
from quad_mrac.trajectory_template import TRAJECTORIES

PLUGINS = ROOT / "tests" / "plugins"  # dummy_pd.py and the entry point that names it


def with_plugin() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, (str(PLUGINS), os.environ.get("PYTHONPATH")))))


def run(script: str, *args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / script), *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=900)


def test_every_implementation_is_found_without_a_list_of_them():
    assert list(POSITION_CONTROLLERS) == ["baseline", "case1", "case2", "pid", "pid_nn"]
    assert list(ATTITUDE_CONTROLLERS) == ["mrac_nn", "pid"]
    assert {"figure_eight", "hover", "step"} <= set(TRAJECTORIES)
    assert all(POSITION_CONTROLLERS[mode].mode == mode for mode in POSITION_CONTROLLERS)


def test_the_nn_modes_are_the_controllers_that_say_so():
    assert [m for m in POSITION_CONTROLLERS if POSITION_CONTROLLERS[m].uses_nn] == ["case1", "case2", "pid_nn"]


def test_a_mode_defined_twice_is_refused_naming_both_classes():
    reg = Registry("thing", "mode", "quad_mrac.registry", "quad_mrac.no_such_group")
    first, second = type("A", (), {"mode": "x"}), type("B", (), {"mode": "x"})
    reg.add(first)
    with pytest.raises(ValueError, match=r"thing mode 'x' is defined twice: .*A and .*B"):
        reg.add(second)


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
    assert bad.returncode == 2 and "allowed: baseline | case1 | case2 | pid | pid_nn" in bad.stderr
    bad = run("simulate.py", "--config", str(CONFIG), "--set", "position_controller.mode=fuzzy", "--duration", "0.1",
              "--quiet", "--out", "/nonexistent-never-written", env=with_plugin())
    assert bad.returncode == 2 and "allowed: baseline | case1 | case2 | dummy_pd | pid | pid_nn" in bad.stderr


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
