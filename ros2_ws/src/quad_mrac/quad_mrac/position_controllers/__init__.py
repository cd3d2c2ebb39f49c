"""Position controllers by `mode`: one module per family, one line per mode here."""
from __future__ import annotations

from quad_mrac.position_controller_template import PositionController, PositionControllerParams
from quad_mrac.position_controllers.mrac import (BaselinePositionController, Case2PositionController,
                                                 MracPositionController)
from quad_mrac.position_controllers.pid import PidPositionController
from quad_mrac.position_controllers.pid_nn import PidNnPositionController

POSITION_CONTROLLERS: dict[str, type[PositionController]] = {
    cls.mode: cls for cls in (BaselinePositionController, MracPositionController,
                              Case2PositionController, PidPositionController, PidNnPositionController)
}


def make_position_controller(params: PositionControllerParams) -> PositionController:
    """The controller of ``params.mode`` (validated by PositionControllerParams)."""
    return POSITION_CONTROLLERS[params.mode](params)
