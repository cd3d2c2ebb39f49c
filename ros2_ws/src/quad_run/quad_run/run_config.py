"""One run's configuration: every node's parameter dataclass from one ROS 2 parameter file.

The launcher validates a config with this before it starts any process, and the offline runner
builds its objects from it, so both read the file the same way (quad_msgs_py.parameters). A run may
also change live parameters on the simulated timeline (``--set-at``: :meth:`RunConfig.with_schedule`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable, Sequence

from quad_msgs_py.parameters import (WILDCARD, ConfigError, ScheduledChange, apply_changes, as_tree, config_paths,
                                     flatten, load_params_file, node_instances, parse_entry)
from quad_msgs_py.rates import LockstepRates
from quad_mrac.attitude_controller_template import AttitudeControllerParams
from quad_mrac.attitude_controllers import make_attitude_controller
from quad_mrac.flatness import FlatnessParams
from quad_mrac.position_controller_template import PositionControllerParams
from quad_mrac.position_controllers import make_position_controller
from quad_mrac.trajectory_template import TrajectoryParams
from quad_msgs_py.topics import (ATTITUDE_CONTROLLER, FLATNESS_CONVERTER, POSITION_CONTROLLER, RECORDER, SIMULATOR,
                                 TRAJECTORY_GENERATOR)
from quad_sim.simulator import SimulatorParams

CONTROL_NODES: dict[str, type] = {
    SIMULATOR: SimulatorParams,
    TRAJECTORY_GENERATOR: TrajectoryParams,
    POSITION_CONTROLLER: PositionControllerParams,
    FLATNESS_CONVERTER: FlatnessParams,
    ATTITUDE_CONTROLLER: AttitudeControllerParams,
}
OFFLINE_PARAMS = "params.yaml"  # what an offline run (scripts/simulate.py) writes beside its series.npz
NODE_NAMES = (*CONTROL_NODES, RECORDER)


@dataclass
class RunConfig:
    """The parameters of the five nodes that make the closed loop (the recorder's are its own)."""
    simulator: SimulatorParams
    trajectory_generator: TrajectoryParams
    position_controller: PositionControllerParams
    flatness_converter: FlatnessParams
    attitude_controller: AttitudeControllerParams
    rates: LockstepRates  # the lockstep's rates, one set for every node
    source: str  # the config file(s) it came from (config_source)
    schedule: tuple[ScheduledChange, ...] = ()  # changes of live parameters during the run, in time order

    def with_schedule(self, changes: Iterable[ScheduledChange]) -> "RunConfig":
        """This config with ``changes`` scheduled, each checked in time order as the node checks it
        when it applies it (ParameterError / ReadOnlyError naming node, parameter and value)."""
        changes = sorted(changes, key=lambda c: c.time)
        current = {name: getattr(self, name) for name in CONTROL_NODES}
        for change in changes:
            if change.node not in CONTROL_NODES:
                raise ConfigError(f"--set-at {change.time} {change.node}.{change.name}: unknown node '{change.node}'; "
                                  f"nodes with parameters to change are: {', '.join(CONTROL_NODES)}")
            (current[change.node],) = apply_changes((CONTROL_NODES[change.node],), [current[change.node]],
                                                    {change.name: change.value}, change.node)
        return replace(self, schedule=tuple(changes))

    @property
    def decimation(self) -> int:
        """Lockstep ticks per position-controller step."""
        return self.rates.decimation

    def check_consistency(self) -> None:
        """Cross-node rules: physics_dt divides the tick; the values two nodes share are equal; what
        a controller's mode measures is published; each controller builds with the run's rates."""
        self.simulator.substeps(self.rates)
        masses = {self.position_controller.nominal_mass, self.flatness_converter.nominal_mass}
        if len(masses) > 1:
            raise ConfigError("'nominal_mass' differs between position_controller and flatness_converter; "
                              "set it once under '/**'")
        if self.position_controller.gravity_feedforward != self.flatness_converter.gravity_feedforward:
            raise ConfigError("'gravity_feedforward' differs between position_controller and "
                              "flatness_converter; set it once under '/**'")
        # a mode's checks against the rates (a filter's cut-off under Nyquist) run when it is built
        built = {POSITION_CONTROLLER: make_position_controller(self.position_controller, self.rates),
                 ATTITUDE_CONTROLLER: make_attitude_controller(self.attitude_controller, self.rates)}
        for node, controller in built.items():
            if controller.measures and not self.simulator.imu.publish:
                raise ConfigError(f"{node}.mode '{controller.mode}' reads {', '.join(t.name for t in controller.measures)}"
                                  f"{' as configured' if not type(controller).measures else ''}, which the simulator "
                                  "publishes only with simulator.imu.publish: true")


def one_rate_set(by_node: dict[str, LockstepRates]) -> LockstepRates:
    """The rates every node got; a ConfigError when one node was given others (they belong under `/**`)."""
    first = next(iter(by_node.values()))
    for name in ("attitude_rate", "position_rate"):
        values = {node: getattr(rates, name) for node, rates in by_node.items()}
        if len(set(values.values())) > 1:
            raise ConfigError(f"'{name}' differs between nodes {values}; set it once under '/**'")
    return first


def config_source(path: str | Path | Sequence[str | Path]) -> str:
    """How a (layered) config is named in metrics and reports: its files joined by ' + '."""
    return " + ".join(str(p) for p in config_paths(path))


def load_run_config(path: str | Path | Sequence[str | Path], overrides: Iterable[str] = (),
                    duration: float | None = None, launcher_file: bool = False,
                    schedule: Iterable[ScheduledChange] = ()) -> RunConfig:
    """Parse and validate ``path`` (one file, or several layered as ROS 2's repeated
    ``--params-file``, later wins: quad_msgs_py.parameters.params_tree) plus ``--set NODE.PARAM=VALUE``
    overrides (and ``--duration``, and the ``--set-at`` changes of ``schedule``).

    ``launcher_file``: ``path`` is a params file scripts/launch.py wrote for a run. Besides the five
    dataclasses' parameters it holds values of the nodes' own parameter classes (the simulator
    node's status_file, ...), which the launcher validated with those classes; they are left out
    here, as rcl leaves out the ``/**`` entries a node does not declare. A node's ``set_at`` entries
    (in any file: the node's own schedule of live changes) join ``schedule``. Otherwise every
    parameter of a node must be one of its dataclass's. Raises ConfigError / ParameterError with a one-line
    message naming what is wrong."""
    overrides = list(overrides)
    tree = load_params_file(path)
    schedule = [*schedule, *(parse_entry(node, entry) for node in CONTROL_NODES
                             for entry in tree.get(node, {}).pop("set_at", []))]
    if launcher_file:
        tree = {node: {k: v for k, v in values.items()
                       if k in {*flatten(CONTROL_NODES[node]()), *flatten(LockstepRates())}}
                if node in CONTROL_NODES else values for node, values in tree.items()}
    both = {name: node_instances(tree, name, (cls, LockstepRates), NODE_NAMES, overrides)
            for name, cls in CONTROL_NODES.items()}
    nodes = {name: params for name, (params, _) in both.items()}
    nodes["rates"] = one_rate_set({name: rates for name, (_, rates) in both.items()})
    if duration is not None:
        if not 0.0 < duration < math.inf:
            raise ConfigError(f"--duration must be a finite number > 0, got {duration}")
        nodes["simulator"] = replace(nodes["simulator"], duration=float(duration))
    cfg = RunConfig(**nodes, source=config_source(path))
    cfg.check_consistency()
    return cfg.with_schedule(schedule)


def params_tree(cfg: RunConfig) -> dict[str, dict[str, Any]]:
    """``cfg`` as a ROS 2 parameter file's content ({node: {"ros__parameters": {...}}}: the rates
    under ``/**``, every parameter of the five nodes, the schedule as the nodes' ``set_at``), which
    :func:`load_run_config` reads back to ``cfg``."""
    tree: dict[str, dict[str, Any]] = {}
    for name, params in ((WILDCARD, cfg.rates), *((n, getattr(cfg, n)) for n in CONTROL_NODES)):
        body = as_tree(params)
        entries = [change.entry() for change in cfg.schedule if change.node == name]
        if entries:
            body["set_at"] = entries
        tree[name] = {"ros__parameters": body}
    return tree
