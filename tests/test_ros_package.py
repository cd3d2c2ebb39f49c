"""The workspace as ROS 2 packages: package.xml dependencies rosdep resolves, console entry points
for every node and command, configs and docs in share/quad_run/ found from an install, parameters
checked before any numba kernel compiles, a numba cache numba can write; and a colcon build into a
temporary directory, run from its install."""
import ast
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from quad_msgs_py.jit import cache_dir
from quad_msgs_py.topics import GRAPH_STATUS, GRAPH_TOPICS
from quad_launcher.graph import NODE_MODULES, RECORDER_MODULE
from quad_run.paths import find_root

ROOT = Path(__file__).resolve().parents[1]
PYTHON = str(ROOT / ".venv" / "bin" / "python")
SRC = ROOT / "ros2_ws" / "src"
PACKAGES = tuple(sorted(p.parent.name for p in SRC.glob("*/setup.py")))


# Keys rosdep resolves on Ubuntu 24.04 from ros/rosdistro (rosdep/python.yaml: python3-numpy,
# -scipy, -yaml, -matplotlib, -psutil, -pytest; the Jazzy distribution: the ROS packages).
ROSDISTRO_KEYS = {"python3-numpy", "python3-scipy", "python3-yaml", "python3-matplotlib", "python3-psutil",
                  "python3-pytest", "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "diagnostic_msgs",
                  "geometry_msgs", "nav_msgs", "rosgraph_msgs", "sensor_msgs", "trajectory_msgs", "visualization_msgs"}
# import name -> the rosdep key that installs it
IMPORT_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "numba": "python3-numba-pip",
               "mcap": "python3-mcap-pip", "mcap_ros2": "python3-mcap-ros2-support-pip",
               "zstandard": "python3-zstandard-pip", "foxglove": "python3-foxglove-sdk-pip",
               "matplotlib": "python3-matplotlib", "psutil": "python3-psutil",
               "rosbags": "python3-rosbags-pip", "ray": "python3-ray-pip", "pyarrow": "python3-pyarrow-pip",
               "optuna": "python3-optuna-pip", "rclpy": "rclpy", "rcl_interfaces": "rcl_interfaces",
               "diagnostic_msgs": "diagnostic_msgs"}
OWN_KEYS = yaml.safe_load((ROOT / "ros2_ws" / "rosdep.yaml").read_text())


def exec_depends(package: str) -> set[str]:
    return {e.text for e in ET.parse(SRC / package / "package.xml").getroot().iter("exec_depend")}


def imported(package: str) -> set[str]:
    """Top-level names of every module the package's sources import (local imports included)."""
    names = set()
    for path in (SRC / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {package}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_package_a_module_imports_is_an_exec_depend_that_rosdep_resolves(package):
    depends = exec_depends(package)
    missing = {name: IMPORT_KEYS.get(name, "?") for name in imported(package)
               if IMPORT_KEYS.get(name, name) not in depends}
    assert not missing, f"{package}/package.xml lacks exec_depend for imports {missing}"
    unresolved = depends - ROSDISTRO_KEYS - set(OWN_KEYS) - set(PACKAGES)
    assert not unresolved, f"{package}: no rosdep key for {unresolved}"


@pytest.mark.parametrize("package", ["quad_msgs_py", "quad_bag"])
def test_the_message_packages_of_every_graph_topic_are_exec_depends(package):
    """quad_msgs_py imports the message classes; quad_bag writes their schemas (Header and Time
    included: std_msgs, builtin_interfaces)."""
    needed = {t.type.split("/")[0] for t in (*GRAPH_TOPICS, GRAPH_STATUS)} | {"std_msgs", "builtin_interfaces"}
    assert needed <= exec_depends(package)


def test_each_key_of_our_rosdep_file_installs_a_package_requirements_txt_pins():
    pinned = {line.split("==")[0].split("[")[0].lower() for line in (ROOT / "requirements.txt").read_text().splitlines()
              if "==" in line and not line.startswith("#")}
    used = set().union(*(exec_depends(p) for p in PACKAGES))
    for key, rules in OWN_KEYS.items():
        assert key in used, f"{key} is defined but no package depends on it"
        assert key not in ROSDISTRO_KEYS
        for platform in ("ubuntu", "debian"):
            (pip_name,) = rules[platform]["pip"]["packages"]
            assert pip_name.lower() in pinned, f"{key}: {pip_name} is not pinned in requirements.txt"


def entry_points(package: str) -> dict[str, str]:
    tree = ast.parse((SRC / package / "setup.py").read_text())
    scripts = next(node for node in ast.walk(tree) if isinstance(node, ast.Dict)
                   and any(isinstance(k, ast.Constant) and k.value == "console_scripts" for k in node.keys))
    lines = ast.literal_eval(scripts.values[0])
    return dict(line.replace(" ", "").split("=") for line in lines)


def test_every_node_and_every_command_has_a_console_entry_point():
    points = {target: (package, name) for package in PACKAGES for name, target in entry_points(package).items()}
    for module in (*NODE_MODULES.values(), RECORDER_MODULE):
        assert f"{module}:main" in points, f"no console entry point runs {module}"
    commands = {p.stem for p in (ROOT / "scripts").glob("*.py") if not p.stem.startswith("bench_")}
    for command in commands:
        wrapper = (ROOT / "scripts" / f"{command}.py").read_text()
        called = re.search(r"from (quad_\w+\.[\w.]+) import (\w+)", wrapper)
        assert called and f"{called[1]}:{called[2]}" in points, f"scripts/{command}.py has no console entry point"


def test_shipped_files_are_found_in_a_checkout_and_in_an_install_prefix(tmp_path):
    assert find_root(SRC / "quad_run" / "quad_run" / "paths.py") == ROOT
    prefix = tmp_path / "install" / "quad_run"
    module = prefix / "lib" / "python3.11" / "site-packages" / "quad_run" / "paths.py"
    module.parent.mkdir(parents=True)
    module.touch()
    (prefix / "share" / "quad_run" / "config").mkdir(parents=True)
    assert find_root(module) == prefix / "share" / "quad_run"


def test_the_numba_cache_is_in_the_environment_if_writable_else_in_the_user_cache(tmp_path):
    env, home = tmp_path / "venv", tmp_path / "home_cache"
    env.mkdir()
    assert cache_dir(env, home, "abc") == env / "var" / "quad_mrac_numba" / "abc"
    blocked = tmp_path / "file"
    blocked.write_text("a file where the environment's var/ would be created")
    assert cache_dir(blocked, home, "abc") == home / "quad_mrac_numba" / "abc"


KERNEL_MODULE = """from quad_msgs_py.jit import kernel


@kernel
def twice(x):
    return 2.0 * x
"""
CALL = ("import json; from teamkernels.sub.k import twice; "
        "print(json.dumps([twice(1.5), sum(twice.stats.cache_hits.values()), sum(twice.stats.cache_misses.values())]))")


def test_a_copy_of_a_package_elsewhere_loads_the_kernels_another_copy_compiled_and_an_edit_compiles(tmp_path):
    """A Ray worker's unpacked copy of our packages, or a colcon install, finds the cache of the source
    tree: numba's place for a kernel is its module's path inside its package."""
    def call(root: Path) -> list:
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_LOCATOR_CLASSES"}
        res = subprocess.run([PYTHON, "-c", CALL], capture_output=True, text=True, timeout=300,
                             env=dict(env, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(root)))
        assert res.returncode == 0, res.stderr[-2000:]
        return json.loads(res.stdout)

    for root in (tmp_path / "a", tmp_path / "b"):
        (root / "teamkernels" / "sub").mkdir(parents=True)
        (root / "teamkernels" / "__init__.py").touch()
        (root / "teamkernels" / "sub" / "__init__.py").touch()
        (root / "teamkernels" / "sub" / "k.py").write_text(KERNEL_MODULE)
    assert call(tmp_path / "a") == [3.0, 0, 1]  # compiled
    assert call(tmp_path / "b") == [3.0, 1, 0]  # the same source elsewhere: loaded
    assert [p.relative_to(tmp_path / "numba").parent for p in compiled_kernels(tmp_path / "numba")] == [
        Path("teamkernels") / "sub"]
    (tmp_path / "b" / "teamkernels" / "sub" / "k.py").write_text(KERNEL_MODULE.replace("2.0", "3.0"))
    assert call(tmp_path / "b") == [4.5, 0, 1]  # an edited copy compiles its own


def compiled_kernels(cache: Path) -> list[Path]:
    return list(cache.rglob("*.nbi"))  # numba's index file of every cached (so compiled) function


@pytest.mark.parametrize("command", [
    [str(ROOT / "scripts" / "launch.py"), "--set", "position_controller.mode=fuzzy", "--no-bag"],
    [str(ROOT / "scripts" / "simulate.py"), "--set", "position_controller.mode=fuzzy"],
    ["-m", "quad_mrac.nodes.position_controller_node", "--ros-args", "-p", "mode:=fuzzy"],
    ["-m", "quad_mrac.nodes.trajectory_generator_node", "--ros-args", "-p", "position_rate:=-1.0"],
    ["-m", "quad_mrac.nodes.attitude_controller_node", "--ros-args", "-p", "mode:=fuzzy"],
], ids=["launch", "simulate", "position_controller", "trajectory_generator", "attitude_controller"])
def test_a_bad_parameter_is_refused_before_any_kernel_compiles(tmp_path, command):
    cache = tmp_path / "numba"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    res = subprocess.run([PYTHON, *command], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert res.returncode == 2, res.stderr[-2000:]
    assert re.search(r"parameter '(mode|position_rate)' = ('fuzzy'|-1\.0) is invalid", res.stderr), res.stderr
    assert compiled_kernels(cache) == []


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    """The workspace (and the example) built by colcon into a temporary directory."""
    base = tmp_path_factory.mktemp("colcon")
    res = subprocess.run([str(ROOT / ".venv" / "bin" / "colcon"), "--log-base", str(base / "log"), "build",
                          "--base-paths", str(SRC), str(ROOT / "examples"), "--build-base", str(base / "build"),
                          "--install-base", str(base / "install")], capture_output=True, text=True, cwd=base,
                         timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return base / "install"


def install_env(install: Path, numba: Path) -> dict[str, str]:
    """The environment of install/setup.bash as far as Python goes: the install's packages first."""
    paths = [str(p) for p in sorted(install.glob("*/lib/python3*/site-packages"))]
    return dict(os.environ, PYTHONPATH=os.pathsep.join(paths), NUMBA_CACHE_DIR=str(numba))


def from_install(install: Path, package: str, command: str, *args: str, cwd: Path, numba: Path):
    """``ros2 run PACKAGE COMMAND ARGS``: the installed console script."""
    return subprocess.run([str(install / package / "lib" / package / command), *args], capture_output=True,
                          text=True, cwd=cwd, env=install_env(install, numba), timeout=300)


@pytest.mark.slow
def test_a_colcon_install_ships_configs_and_docs_and_refuses_a_bad_value_before_compiling(install, tmp_path):
    share = install / "quad_run" / "share" / "quad_run"
    assert {p.name for p in (share / "config").iterdir()} >= {"paper.yaml", "paper_T10.yaml"}
    assert (share / "docs" / "architecture.md").is_file()
    for package, command in [("quad_sim", "simulator"), ("quad_mrac", "position_controller"), ("quad_bag", "recorder"),
                             ("pd_position_controller", "pd_position_controller"), ("quad_launcher", "quad-launch")]:
        assert (install / package / "lib" / package / command).is_file(), command
    root = subprocess.run([PYTHON, "-c", "from quad_run.paths import ROOT; print(ROOT)"], capture_output=True,
                          text=True, cwd=tmp_path, env=install_env(install, tmp_path / "numba"))
    assert Path(root.stdout.strip()) == share  # the installed sources look in the install's share/
    # the docs page the installed sources generate is the installed one (and found in share/)
    docs = from_install(install, "quad_run", "quad-param-docs", "--check", cwd=tmp_path, numba=tmp_path / "numba")
    assert docs.returncode == 0, docs.stderr[-2000:]
    # the default config comes from share/quad_run/config; the bad value is refused before any kernel compiles
    bad = from_install(install, "quad_launcher", "quad-launch", "--set", "position_controller.mode=fuzzy", "--no-bag",
                       cwd=tmp_path, numba=tmp_path / "numba")
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1] == (
        "launch.py: position_controller: parameter 'mode' = 'fuzzy' is invalid; allowed: baseline | case1 | case2 | indi | l1_se3 | pid | pid_nn | se3")
    assert "Traceback" not in bad.stderr and compiled_kernels(tmp_path / "numba") == []
