"""Mass, inertia and CoG schedule of the true plant (section 3.3 of the article, and our events).

The plant flies with mass ``m * s_m(t)``, inertia ``I_b * s_J(t)`` and its centre of gravity at
``c(t)`` (body frame, from the rotor centre where thrust and drag act; quad_sim.dynamics). The
values start at the initial ones; each event i at ``event_time[i]`` moves them to
``event_mass_scale[i]``, ``event_inertia_scale[i]`` and ``event_cog_offset[3 i:3 i + 3]``, as a
step when ``event_ramp[i]`` is 0 (a cargo drop) or linearly over ``event_ramp[i]`` seconds
(spraying). Events are parallel tuples because ROS parameters have no list of mappings. A payload
attached or dropped is one event whose mass, inertia and CoG change together (docs/scenarios.md
derives them from the payload's mass and position); the article's mass step is the payload drop
without a CoG change. Default: the article, 1.2x until t = 35 s, then 1.0x, CoG at the centre.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from quad_msgs_py.jit import Packed
from quad_msgs_py.parameters import ParameterError, spec

# The values the schedule gives at a time (MassSchedule.values), in order.
SCALES = Packed()
SCALE_MASS = SCALES.index("mass_scale")  # s_m [-]
SCALE_INERTIA = SCALES.index("inertia_scale")  # s_J [-]
SCALE_COG = SCALES.part("cog_offset", 3)  # c, body FLU [m]
N_SCALES = SCALES.size
# One change point of the schedule (MassSchedule.change_points).
EVENT = Packed()
EVENT_TIME = EVENT.index("time")  # [s]
EVENT_RAMP = EVENT.index("ramp")  # [s]
EVENT_SCALES = EVENT.part("scales", N_SCALES)  # the values after it


@dataclass
class ScenarioParams:
    """Mass / inertia schedule (scales of VehicleParams.mass and .inertia) and CoG offset."""
    initial_mass_scale: float = spec(1.2, exclusive_minimum=0.0, unit="-")  # s_m until the first event; article 3.3
    initial_inertia_scale: float = spec(1.2, exclusive_minimum=0.0, unit="-")  # s_J until the first event; article 3.3
    event_time: tuple[float, ...] = spec((35.0,), minimum=0.0, unit="s")  # start of each event; article 3.3
    event_mass_scale: tuple[float, ...] = spec((1.0,), exclusive_minimum=0.0, unit="-")  # s_m after each event; article 3.3
    event_inertia_scale: tuple[float, ...] = spec((1.0,), exclusive_minimum=0.0, unit="-")  # s_J after each event; article 3.3
    # Duration of each event's linear ramp, 0 = step. Ours: the article's change is a step.
    event_ramp: tuple[float, ...] = spec((0.0,), minimum=0.0, unit="s")
    # CoG offset c = (x, y, z) from the rotor centre until the first event, body FLU. Ours: the
    # article has the CoG at the centre.
    initial_cog_offset: tuple[float, ...] = spec((0.0, 0.0, 0.0), length=3, unit="m")
    # c after each event, three values (x, y, z) per entry of event_time, or three for all of them,
    # body FLU. Ours.
    event_cog_offset: tuple[float, ...] = spec((0.0, 0.0, 0.0), unit="m")

    def validate(self, node: str, prefix: str = "") -> None:
        """Parallel event tuples of one length (three CoG values per event); events in time order,
        each ramp over before the next event starts. ``prefix``: the dotted name of this group in
        the node's parameters."""
        n = len(self.event_time)
        for name in ("event_mass_scale", "event_inertia_scale", "event_ramp"):
            value = getattr(self, name)
            if len(value) != n:
                raise ParameterError(node, prefix + name, value,
                                     f"{n} values, one per entry of {prefix}event_time")
        if len(self.event_cog_offset) not in (3, 3 * n):
            raise ParameterError(node, prefix + "event_cog_offset", self.event_cog_offset,
                                 f"3 values (the same after every event) or {3 * n}, 3 per entry of "
                                 f"{prefix}event_time")
        for i in range(1, n):
            if self.event_time[i] < self.event_time[i - 1] + self.event_ramp[i - 1]:
                raise ParameterError(node, prefix + "event_time", self.event_time,
                                     "times in increasing order, each at or after the end of the "
                                     f"previous event's ramp ({prefix}event_ramp)")


class MassSchedule:
    """(mass_scale, inertia_scale, c_x, c_y, c_z) at time t: O(log events) pure Python."""

    def __init__(self, params: ScenarioParams) -> None:
        self._times = list(params.event_time)
        self._ramps = list(params.event_ramp)
        cog = params.event_cog_offset
        if len(cog) == 3:
            cog = cog * len(self._times)
        self._after = [(m, j, *cog[3 * i:3 * i + 3])
                       for i, (m, j) in enumerate(zip(params.event_mass_scale, params.event_inertia_scale))]
        self.initial = (params.initial_mass_scale, params.initial_inertia_scale, *params.initial_cog_offset)
        self._before = [self.initial] + self._after[:-1]

    def change_points(self) -> np.ndarray:
        """(events, EVENT.size): each event's time, ramp and the values after it (EVENT layout)."""
        points = np.zeros((len(self._times), EVENT.size))
        points[:, EVENT_TIME], points[:, EVENT_RAMP] = self._times, self._ramps
        points[:, EVENT_SCALES] = np.reshape(self._after, (-1, N_SCALES))
        return points

    def values(self, t: float) -> tuple[float, ...]:
        """(s_m, s_J, c_x, c_y, c_z) in effect at time t [s] (a step takes effect at its event time)."""
        i = bisect.bisect_right(self._times, t) - 1
        if i < 0:
            return self._before[0]
        elapsed = t - self._times[i]
        ramp = self._ramps[i]
        after = self._after[i]
        if elapsed >= ramp:
            return after
        before = self._before[i]
        f = elapsed / ramp
        return tuple(b + f * (a - b) for a, b in zip(after, before))

    def scales(self, t: float) -> tuple[float, float]:
        """(s_m, s_J) in effect at time t [s]."""
        return self.values(t)[:2]
