"""A plain PD position controller that takes the place of the graph's ``position_controller``.

    u = a_d + kp (p_d - p) + kd (v_d - R V^b) + g e3    (world frame [m/s^2]: u of the article's eq (11))

(without g when the graph's ``gravity_feedforward`` has the converter add it).

Written against the public lockstep API only (quad_lockstep.api): it never sees
/lockstep/status. Run it beside a launcher that leaves the role free:

    .venv/bin/python scripts/launch.py --external position_controller --duration 2
    # in another shell, with the ROS_DOMAIN_ID, run token and --ros-args the launcher prints:
    ROS_DOMAIN_ID=N QUAD_MRAC_RUN_TOKEN=$(cat OUT/run_token) python -m pd_position_controller.node \
        --ros-args --params-file OUT/params.yaml ...

Gains: ``--set position_controller.kp=4.0`` on the launcher (or ``-p kp:=4.0`` here); both are live
(``/set_parameters``, ``--set-at 1.0 position_controller.kp=6``), applied from the next tick on.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from quad_msgs_py import state as S
from quad_msgs_py.kinematics import inertial_velocity
from quad_lockstep.api import LockstepNode, run
from quad_msgs_py.parameters import spec
from quad_msgs_py.topics import ACCEL_CMD, ODOM, POSITION_CONTROLLER, REFERENCE


@dataclass
class PDGains:
    kp: float = spec(4.0, exclusive_minimum=0.0, unit="1/s^2", live=True)  # position gain
    kd: float = spec(3.0, minimum=0.0, unit="1/s", live=True)  # velocity gain
    gravity: float = spec(9.81, exclusive_minimum=0.0, unit="m/s^2")  # g
    gravity_feedforward: bool = spec(False)  # the graph's `/**` value: the converter adds g


def pd_law(state: np.ndarray, reference: np.ndarray, gains: PDGains) -> np.ndarray:
    """u (3,) [m/s^2] of the module docstring from the state (12,) and the reference (10,)."""
    velocity = np.zeros(3)
    inertial_velocity(state, velocity)
    return (reference[S.REF_ACCELERATION] + gains.kp * (reference[S.REF_POSITION] - state[S.POSITION])
            + gains.kd * (reference[S.REF_VELOCITY] - velocity)
            + np.array([0.0, 0.0, 0.0 if gains.gravity_feedforward else gains.gravity]))


class PDPositionController(LockstepNode):
    ROLE = POSITION_CONTROLLER
    PARAMETERS = (PDGains,)

    @classmethod
    def warm_up(cls, params):  # before the handshake: numba compiles the kinematics kernel on first use
        super().warm_up(params)
        pd_law(np.zeros(S.SIZE), np.zeros(S.REF_SIZE), params[0])

    def on_tick(self, k, t, inputs):
        (gains,) = self.params
        return {ACCEL_CMD.name: pd_law(inputs[ODOM.name], inputs[REFERENCE.name], gains)}


def main(args: list[str] | None = None) -> int:
    return run(PDPositionController, args)


if __name__ == "__main__":
    sys.exit(main())
