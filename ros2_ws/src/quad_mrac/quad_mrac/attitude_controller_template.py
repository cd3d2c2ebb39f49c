"""The attitude-controller role: parameters and the one interface every `mode` implements.

An attitude controller turns the attitude command (roll_d, pitch_d, yaw_d, T) of the flatness
converter into body torques; the rotor mixer (quad_msgs_py.rotor) then gives the rotor speeds. A new
attitude controller is one new module in quad_mrac.attitude_controllers (or a team's package, through
the entry-point group ``quad_mrac.attitude_controllers``) with a subclass of
:class:`AttitudeController` that sets ``mode``: it registers itself in :data:`ATTITUDE_CONTROLLERS`.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np

from quad_msgs_py.jit import Workspace
from quad_msgs_py.rates import LockstepRates
from quad_msgs_py.parameters import groups, spec
from quad_msgs_py.registry import Registry
from quad_msgs_py.topics import Topic
from quad_mrac.position_controller_template import NeuralNetworkParams, ReferenceModelParams
from quad_msgs_py.vehicle_params import RotorParams

ATTITUDE_CONTROLLERS: Registry[AttitudeController] = Registry(
    "attitude controller", "mode", "quad_mrac.attitude_controllers", "quad_mrac.attitude_controllers")


@dataclass
class AttitudeMracParams:
    """Our attitude MRAC in the article's style (its reference [4] is not available to us):
    per-angle reference model (12), baseline (17) from the nominal inertia, NN (13) with laws (21).
    Values are ours: a reference model 5x faster than the position loop's omega_n = 5 rad/s."""
    reference_model: ReferenceModelParams = spec(
        default_factory=lambda: ReferenceModelParams(omega_n=25.0, damping=1.0))
    nn: NeuralNetworkParams = spec(
        default_factory=lambda: NeuralNetworkParams(hidden=20, gamma_w=50.0, gamma_v=1.0,
                                                    init="random", init_scale=0.1))
    lyapunov_q: float = spec(1.0, exclusive_minimum=0.0, unit="-", live=True)  # Q = lyapunov_q I_6


@dataclass
class AttitudeControllerParams:
    """Parameters of the `attitude_controller` node."""
    mode: str = spec("mrac_nn", choices=ATTITUDE_CONTROLLERS)  # control law (quad_mrac.attitude_controllers)
    nominal_inertia: tuple[float, ...] = spec((2.9e-5, 3.585e-5, 5.0e-5), exclusive_minimum=0.0,
                                              length=3, unit="kg m^2")  # I_bar diagonal known to the controller
    mrac: AttitudeMracParams = spec(default_factory=AttitudeMracParams)
    # Each mode's own parameters, `<mode>.*` (a mode's Params: pid's AttitudePidParams)
    modes: dict[str, Any] = groups(ATTITUDE_CONTROLLERS.parameter_groups)
    rotor: RotorParams = spec(default_factory=RotorParams)  # geometry and limits the mixer assumes


@dataclass
class AttitudeTelemetry:
    """What an attitude controller exposes per tick (views of its workspace)."""
    torque: np.ndarray  # commanded body torques tau_roll, tau_pitch, tau_yaw (FLU) [N m]
    x_ref: np.ndarray  # reference-model state (6): roll, droll, pitch, dpitch, yaw, dyaw; zeros for pid
    delta_hat: np.ndarray  # NN output (3) [rad/s^2]; zeros for pid


class AttitudeController(ABC):
    """An attitude control law: measured state and attitude command in, body torques out.

    A subclass sets ``mode`` and implements :meth:`build`; the rest is shared. One that sets
    ``Params`` reads its own parameters as ``self.own`` (a subclass of it reads the same group).
    """

    mode: ClassVar[str]
    Params: ClassVar[type | None] = None  # this mode's own parameters, attitude_controller.<mode>.* (a parameter dataclass)
    tuned_fields: ClassVar[tuple[str, ...]] = ()  # workspace fields computed from live parameters (controller_workspace.retune)
    # what it reads besides the odometry and the command (of the role's measures, quad_msgs_py.tick_plan),
    # decoded into its workspace's SENSED field before each step (quad_mrac.controller_workspace)
    measures: ClassVar[tuple[Topic, ...]] = ()

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        ATTITUDE_CONTROLLERS.admit(cls)

    def __init__(self, params: AttitudeControllerParams, rates: LockstepRates) -> None:
        self.params, self.rates = params, rates
        group = ATTITUDE_CONTROLLERS.group_of(type(self))
        self.own = None if group is None else params.modes[group]  # the instance of Params, or None
        self.dt = rates.tick_dt  # controller step [s]
        self.kernel, self.ws = self.build()
        ws = self.ws
        self._telemetry = AttitudeTelemetry(torque=ws["out"], x_ref=ws["x_ref"], delta_hat=ws["delta"])

    @abstractmethod
    def build(self) -> tuple[Callable, Workspace]:
        """The step kernel ``kernel(state, command, buf, layout)`` and its workspace (made with
        quad_mrac.controller_workspace, so the torques land in its OUT field).

        state: 12-vector (quad_msgs_py.state); command: (roll_d, pitch_d, yaw_d, T)."""

    def update(self, state: np.ndarray, command: np.ndarray) -> np.ndarray:
        """One step: the body torques (3,) [N m] (a view)."""
        self.kernel(state, command, self.ws.buf, self.ws.layout)
        return self.ws["out"]

    def telemetry(self) -> AttitudeTelemetry:
        """Diagnostics of the last step (views, updated in place by every step)."""
        return self._telemetry
