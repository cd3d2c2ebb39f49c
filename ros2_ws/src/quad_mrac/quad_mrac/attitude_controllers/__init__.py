"""Attitude controllers by `mode`: one module per law, one line per mode here."""
from __future__ import annotations

from quad_mrac.attitude_controller_template import AttitudeController, AttitudeControllerParams
from quad_mrac.attitude_controllers.mrac_nn import MracNnAttitudeController
from quad_mrac.attitude_controllers.pid import PidAttitudeController

ATTITUDE_CONTROLLERS: dict[str, type[AttitudeController]] = {
    cls.mode: cls for cls in (MracNnAttitudeController, PidAttitudeController)
}


def make_attitude_controller(params: AttitudeControllerParams) -> AttitudeController:
    """The controller of ``params.mode`` (validated by AttitudeControllerParams)."""
    return ATTITUDE_CONTROLLERS[params.mode](params)
