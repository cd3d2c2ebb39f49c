"""What the robustness study flies: the T = 10 s eight of config/paper_T10.yaml under every plant
preset of config/scenarios/, and every trajectory preset there on the calm plant.

A preset is a ROS 2 parameter file layered on the base (later file wins, as ROS 2's repeated
``--params-file``). One that sets ``trajectory_generator`` parameters is a trajectory preset; it is
flown on top of calm.yaml (or the base alone when there is none). Its description is its leading
comment without the header line and the indented usage example.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quad_msgs_py.parameters import load_params_file
from quad_run.paths import CONFIG_DIR

BASE = CONFIG_DIR / "paper_T10.yaml"
SCENARIOS = CONFIG_DIR / "scenarios"
CALM = "calm"


@dataclass(frozen=True)
class Preset:
    name: str  # the file's stem; "calm" is the reference of the others
    files: tuple[Path, ...]  # the layered config, base first
    description: str
    trajectory: bool  # a trajectory preset (flown on calm) rather than a plant preset (the eight)


def description(path: Path) -> str:
    """The preset's leading comment, less its first line and its indented usage lines."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line)
    return " ".join(line[1:].strip() for line in lines[1:] if not line.startswith("#  "))


def discover(directory: Path = SCENARIOS, base: Path = BASE) -> list[Preset]:
    """calm first (the base alone when the directory has no calm.yaml), then the plant presets,
    then the trajectory presets, each group by name."""
    paths = sorted(directory.glob("*.yaml"))
    calm_file = directory / f"{CALM}.yaml"
    calm_files = (base, calm_file) if calm_file in paths else (base,)
    calm = Preset(CALM, calm_files, description(calm_file) if calm_file in paths
                  else f"{base.name} as it is", False)
    plant, trajectory = [], []
    for path in paths:
        if path == calm_file:
            continue
        if "trajectory_generator" in load_params_file(path):
            trajectory.append(Preset(path.stem, (*calm_files, path), description(path), True))
        else:
            plant.append(Preset(path.stem, (base, path), description(path), False))
    return [calm, *plant, *trajectory]
