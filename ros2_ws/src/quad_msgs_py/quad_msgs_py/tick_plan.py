"""The tick plan: who computes what on a tick, from which messages, in which order (ours).

This is the lockstep's one declaration of its roles. Each node subscribes to its role's inputs and
waits for a tick's messages by it (quad_lockstep.graph_node.GraphNode.subscribe_ticks), a team's
node takes its role's inputs from it (quad_lockstep.api), and the graph's readers follow from it
(:func:`readers`). The offline runner's loop (quad_offline.closed_loop.lockstep) is written in its
order; the tests that fly the graph against it bit for bit hold the two equal. A role's outputs
are the topics it publishes (``Topic.publisher``).

Tick k starts when the simulator publishes /clock and the odometry of x_k, stamped t_k; the roles
below then compute in this order, and the simulator's step ends the tick. Between two position
ticks (k % (attitude_rate / position_rate) != 0) a role computes from ``between`` (nothing: it
skips the tick; its last outputs hold, in the graph and in the offline runner alike). A mode that
measures more (INDI: the accelerometer and the rotor speeds) names those of its role's ``measures``
it reads (its class's ``measures``): they join what it computes from on every tick it computes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from quad_msgs_py.topics import (ACCEL_CMD, ATTITUDE_CMD, ATTITUDE_CONTROLLER, FLATNESS_CONVERTER, GRAPH_TOPICS, IMU,
                                 MOTOR_CMD, ODOM, POSITION_CONTROLLER, REFERENCE, ROTOR_SPEEDS, SIMULATOR,
                                 TRAJECTORY_GENERATOR, Topic)


@dataclass(frozen=True)
class RoleTick:
    """One role's part of every tick."""
    node: str
    inputs: tuple[Topic, ...]  # what a position tick computes from, in the order the role's step takes them
    between: tuple[Topic, ...]  # what a tick between position ticks computes from (empty: the role skips it)
    computes: str  # what, in the article's terms (docs/architecture.md, "One tick k")
    measures: tuple[Topic, ...] = ()  # what a mode may compute from as well, after those (in this order)

    def measured(self, mode_measures: tuple[Topic, ...]) -> tuple[Topic, ...]:
        """The role's ``measures`` a mode reads (ValueError for one the role does not offer)."""
        unknown = [t.name for t in mode_measures if t not in self.measures]
        if unknown:
            raise ValueError(f"{self.node} offers no measurement {', '.join(unknown)} "
                             f"(it offers {', '.join(t.name for t in self.measures) or 'none'})")
        return tuple(t for t in self.measures if t in mode_measures)

    @property
    def outputs(self) -> tuple[Topic, ...]:
        """The topics the role publishes, in the order of quad_msgs_py.topics.GRAPH_TOPICS."""
        return tuple(t for t in GRAPH_TOPICS if t.publisher == self.node)

    def needs(self, decimation: int, measured: tuple[Topic, ...] = ()) -> Callable[[int], tuple[str, ...]]:
        """The topic names tick k computes from (quad_lockstep.ticks.TickInputs' ``needs``), with
        position ticks ``decimation`` ticks apart and the mode's ``measured`` (:meth:`measured`)."""
        extra = tuple(t.name for t in measured)
        position = tuple(t.name for t in self.inputs) + extra
        between = tuple(t.name for t in self.between) + extra if self.between else ()
        if position == between or decimation == 1:
            return lambda k: position
        return lambda k: position if k % decimation == 0 else between


PLAN = (
    RoleTick(TRAJECTORY_GENERATOR, (ODOM,), (ODOM,),
             "r = trajectory.sample(t) of every position tick up to k + 1 (the odometry is the trigger only)"),
    RoleTick(POSITION_CONTROLLER, (ODOM, REFERENCE), (),
             "u_k = the mode's law at (odom_k, r_k); MRAC: eq (11) with Delta_hat of (13)", (IMU, ROTOR_SPEEDS)),
    RoleTick(FLATNESS_CONVERTER, (ACCEL_CMD, ODOM, REFERENCE), (),
             "(roll_d, pitch_d, yaw_d, T) = convert(u_k, yaw_k, yaw_d,k): eq (7)"),
    RoleTick(ATTITUDE_CONTROLLER, (ODOM, ATTITUDE_CMD), (ODOM,),
             "torques = update(odom_k, the latest attitude command); the mixer: clamped rotor thrusts, speeds",
             (ROTOR_SPEEDS,)),
    RoleTick(SIMULATOR, (MOTOR_CMD,), (MOTOR_CMD,),
             "integrate [t_k, t_k+1) with the rotor speeds held: eqs (3)-(5); then tick k + 1's odometry"),
)
"""The roles of a tick, in the order they compute."""

ROLE = {role.node: role for role in PLAN}


def readers(topic: Topic) -> tuple[str, ...]:
    """The nodes that compute from ``topic`` in every mode, in the plan's order (the recorder comes
    on top; a role's ``measures`` have readers only in the modes that measure them)."""
    return tuple(r.node for r in PLAN if topic in r.inputs or topic in r.between)


def table() -> str:
    """The plan as the markdown table of docs/architecture.md, "One tick k"."""
    rows = ["| role | position ticks compute from | other ticks | a mode may add | publishes | computes |",
            "|---|---|---|---|---|---|"]
    for role in PLAN:
        rows.append(f"| {role.node} | {', '.join(f'`{t.name}`' for t in role.inputs)} | "
                    f"{', '.join(f'`{t.name}`' for t in role.between) or 'skipped'} | "
                    f"{', '.join(f'`{t.name}`' for t in role.measures) or '-'} | "
                    f"{', '.join(f'`{t.name}`' for t in role.outputs)} | {role.computes} |")
    return "\n".join(rows)
