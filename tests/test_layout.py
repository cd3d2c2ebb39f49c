"""The packages import only downwards (docs/architecture.md, "Packages and what each may import")."""
import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
PACKAGES = ("quad_msgs_py", "quad_sim", "quad_mrac", "quad_bag", "quad_run")
MAY_IMPORT = {
    "quad_msgs_py": set(),
    "quad_sim": {"quad_msgs_py"},
    "quad_mrac": {"quad_msgs_py"},  # controllers never see the plant: no quad_sim
    "quad_bag": {"quad_msgs_py"},
    "quad_run": {"quad_msgs_py", "quad_sim", "quad_mrac", "quad_bag"},
}


def imported_modules(path: Path) -> set[str]:
    """Every absolute import of a file, top-level or inside a function."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def imported_packages(path: Path) -> set[str]:
    return {name.split(".")[0] for name in imported_modules(path)} & set(PACKAGES)


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_packages_below_it(package):
    wrong = {str(f.relative_to(SRC)): sorted(imported_packages(f) - MAY_IMPORT[package] - {package})
             for f in (SRC / package / package).rglob("*.py")}
    assert not {f: w for f, w in wrong.items() if w}


def test_the_layout_check_sees_a_forbidden_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from quad_sim.dynamics import derivative\nimport quad_bag.reader\n")
    assert imported_packages(bad) == {"quad_sim", "quad_bag"}


@pytest.mark.parametrize("package", ("quad_msgs_py", "quad_sim", "quad_mrac", "quad_bag"))
def test_core_modules_import_no_rclpy_outside_node_shells(package):
    shells = {"nodes", "lockstep"}
    offenders = [str(f.relative_to(SRC)) for f in (SRC / package / package).rglob("*.py")
                 if not shells & set(f.relative_to(SRC / package / package).parts)
                 and "rclpy" in {n.split(".")[0] for n in imported_modules(f)}]
    assert not offenders


def test_every_contract_topic_is_published_by_a_node_of_the_graph():
    """docs/architecture.md, "How to add a topic": the contract names its publisher and the nodes
    that compute from it; every input a node computes from is checked before it is decoded."""
    from quad_msgs_py.topics import EVERY_NODE, GRAPH_TOPICS, NODE_NAMES
    from quad_msgs_py.validation import CHECKS
    from quad_run.launcher.graph import NODE_MODULES
    assert set(NODE_MODULES) == set(NODE_NAMES)
    for topic in GRAPH_TOPICS:
        assert topic.publisher in (*NODE_NAMES, EVERY_NODE) and set(topic.subscribers) <= set(NODE_NAMES), topic
        assert not topic.subscribers or topic.name in CHECKS, topic


def test_no_module_imports_after_code_or_edits_sys_path():
    """Every module imports at its top, from installed packages (scripts/bootstrap.sh): no import
    waits for code before it, and nothing reaches around the installation through sys.path."""
    root = SRC.parents[1]
    files = [f for d in ("ros2_ws", "scripts", "tests", "examples") for f in (root / d).rglob("*.py")]
    late_import = re.compile(r"noqa: E40[2]|sys\.path\.(insert|append)|sys\.path\s*=")  # [2]: not this line
    offenders = [str(f.relative_to(root)) for f in files if late_import.search(f.read_text())]
    assert files and not offenders
