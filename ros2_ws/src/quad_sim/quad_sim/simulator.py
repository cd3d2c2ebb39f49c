"""The plant of the lockstep: holds the true state and integrates one control tick at a time.

Tick k covers [t_k, t_k+1), t_k = k / attitude_rate. The rotor speeds of the tick's motor command
are held over it (quad_msgs_py.rotor maps them to T, tau and omega_r once), the mass / inertia / CoG
schedule, the rotor efficiencies and the wind are sampled at t_k and held, and eqs (3)-(5) are
integrated in physics_dt substeps (Euler, as the article's 1 ms fixed-step solver, or RK4). The
scenario's effects (ours, docs/scenarios.md; every default off): wind (quad_sim.wind), CoG offset
(quad_sim.scenario, quad_sim.dynamics), motor lag and rotor faults, odometry noise / bias / delay and
the ground (quad_sim.effects), the accelerometer and rotor-speed sensors (quad_sim.imu), and one
registered plant effect (quad_sim.plant_effect_template). The simulator node and the offline runner
call the same tick kernel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quad_msgs_py.frames import through_quaternion
from quad_msgs_py.jit import Packed, kernel
from quad_msgs_py.parameters import ParameterError, groups, spec
from quad_msgs_py.rates import LockstepRates
from quad_msgs_py.run_status import CRASHED, DIVERGED, DONE, RUNNING
from quad_msgs_py import state as S
from quad_msgs_py.state import N_ROTORS
from quad_sim.dynamics import (ENV_COG, ENV_EFFECT, ENV_SIZE, ENV_WIND, GRAVITY, INTEGRATORS, N_CONSTANTS, SCRATCH_ROWS, air_velocity, drag_deceleration,
                               integrate, plant_constants)
from quad_sim.effects import (GroundParams, RotorEffectsParams, SensorParams, corrupt, ground_contact,
                              motor_lag)
from quad_sim.imu import ImuParams, specific_force
from quad_sim.noise import ACCELEROMETER, SENSORS, TURBULENCE, TURBULENCE_START, normals
from quad_sim.plant_effect_template import PLANT_EFFECTS, make_plant_effect
from quad_sim.scenario import (EVENT, EVENT_RAMP, EVENT_SCALES, EVENT_TIME, N_SCALES, SCALE_COG, SCALE_INERTIA,
                               SCALE_MASS, MassSchedule, ScenarioParams)
from quad_sim.wind import N_TURBULENCE, WindParams, advance_turbulence, dryden_discrete, gust, turbulence_axes
from quad_msgs_py.rotor import mixer_matrix, wrench_from_rotor_speeds
from quad_msgs_py.vehicle_params import VehicleParams

FINE, _NOT_FINITE, _TILT, _ALTITUDE, _CRASH = 0, 1, 2, 3, 4  # causes returned by plant_tick


@dataclass
class SimulatorParams:
    """Parameters of the `simulator` node."""
    duration: float = spec(65.0, exclusive_minimum=0.0, unit="s")  # simulated time t_end; article 3.3
    physics_dt: float = spec(0.001, exclusive_minimum=0.0, unit="s")  # integration substep; article 3.3 (1 ms Euler)
    integrator: str = spec("euler", choices=tuple(INTEGRATORS))  # substep method; article: Euler
    initial_position: tuple[float, ...] = spec((1.0, 0.0, 0.0), length=3, unit="m")  # X, Y, Z at t = 0; ours: X_d(0) of the figure eight
    initial_yaw: float = spec(0.0, unit="rad")  # yaw at t = 0; ours
    # Clamp rotor speeds to [speed_min, speed_max] of vehicle.rotor (the Mambo's range); False = ideal
    # rotors (any non-negative speed). Ours: the article does not say. The attitude controller's
    # mixer clamps its command to attitude_controller.rotor's range on its own: for ideal rotors
    # widen that range too.
    rotor_limits: bool = spec(True)
    # Divergence (status "diverged"): a non-finite state, a tilt over max_tilt_deg, or Z below
    # min_altitude. Ours.
    max_tilt_deg: float = spec(80.0, exclusive_minimum=0.0, maximum=180.0, unit="deg")
    min_altitude: float = spec(-0.5, unit="m")  # divergence below this Z (ours)
    vehicle: VehicleParams = spec(default_factory=VehicleParams)
    scenario: ScenarioParams = spec(default_factory=ScenarioParams)
    # Which scenario preset this is, for reports (config/scenarios/*.yaml set it). Ours.
    scenario_name: str = spec("article")
    wind: WindParams = spec(default_factory=WindParams)
    rotors: RotorEffectsParams = spec(default_factory=RotorEffectsParams)
    sensors: SensorParams = spec(default_factory=SensorParams)
    ground: GroundParams = spec(default_factory=GroundParams)
    imu: ImuParams = spec(default_factory=ImuParams)
    effect: str = spec("none", choices=PLANT_EFFECTS)  # a wrench on the plant (quad_sim.plant_effects); ours
    # Each effect's own parameters, `<effect>.*` (an effect's Params; a team's through its entry point)
    effects: dict[str, Any] = groups(PLANT_EFFECTS.parameter_groups)
    seed: int = spec(0, minimum=0, maximum=2**53 - 1, unit="-")  # of the turbulence and the sensor noise; ours
    # ROS node only (wall clock): how long to wait for a tick's motor command, and for discovery.
    input_timeout: float = spec(10.0, exclusive_minimum=0.0, unit="s")
    # for discovery (ours): a hang guard, generous because discovery on a loaded machine takes tens
    # of seconds (a node that died is reported by the launcher at once; docs/reliability.md)
    discovery_timeout: float = spec(120.0, exclusive_minimum=0.0, unit="s")

    def substeps(self, rates: LockstepRates, node: str = "simulator") -> int:
        """Physics substeps per lockstep tick; ParameterError unless physics_dt divides the tick."""
        tick_dt = rates.tick_dt
        n = max(1, round(tick_dt / self.physics_dt))
        if abs(n * self.physics_dt - tick_dt) > 1e-9 * tick_dt:
            raise ParameterError(node, "physics_dt", self.physics_dt,
                                 f"the tick 1/attitude_rate = {tick_dt!r} s divided by a whole number")
        return n

    def validate(self, node: str) -> None:
        """Cross-field checks: the rotor speed range is not empty."""
        rotor = self.vehicle.rotor
        if rotor.speed_min >= rotor.speed_max:
            raise ParameterError(node, "vehicle.rotor.speed_min", rotor.speed_min,
                                 f"< vehicle.rotor.speed_max = {rotor.speed_max!r}")
        self.scenario.validate(node, prefix="scenario.")
        self.ground.validate(node, self.initial_position[2])


# The constant per-run array the tick kernel reads (one argument instead of thirty).
MODEL = Packed()
_CONSTANTS = MODEL.part("constants", N_CONSTANTS)  # quad_sim.dynamics.plant_constants
_MIXER = MODEL.part("mixer", 16)  # the X mixer matrix, row-major
_SPIN = MODEL.part("spin", N_ROTORS)
_THRUST_COEFFICIENT = MODEL.index("thrust_coefficient")
_SPEED_MIN = MODEL.index("speed_min")
_SPEED_MAX = MODEL.index("speed_max")
_DT = MODEL.index("dt")  # one integration substep [s]
_COS_MAX_TILT = MODEL.index("cos_max_tilt")
_MIN_ALTITUDE = MODEL.index("min_altitude")
_TICK_DT = MODEL.index("tick_dt")
_SEED = MODEL.index("seed")
_DISTURBED = MODEL.index("disturbed")  # 1: report the disturbance wrench (any wind, CoG offset, rotor effect)
_WIND_ON = MODEL.index("wind_on")
_WIND_MEAN = MODEL.part("wind_mean", 3)
_TURBULENT = MODEL.index("turbulent")
_TURB_AXES = MODEL.part("turbulence_axes", 9)  # row-major: world = axes (u, v, w)
_TURB_AD = MODEL.part("turbulence_ad", N_TURBULENCE * N_TURBULENCE)
_TURB_LQ = MODEL.part("turbulence_lq", N_TURBULENCE * N_TURBULENCE)
_TURB_C = MODEL.part("turbulence_c", 3 * N_TURBULENCE)
_GUST_START = MODEL.index("gust_start")
_GUST_DURATION = MODEL.index("gust_duration")
_GUST_AMPLITUDE = MODEL.part("gust_amplitude", 3)
_LAG_ON = MODEL.index("lag_on")
_LAG_ALPHA = MODEL.index("lag_alpha")
_LAG_MEAN = MODEL.index("lag_mean")
_SENSORS_ON = MODEL.index("sensors_on")
_SENSOR_NOISY = MODEL.index("sensor_noisy")
_SENSOR_SIGMA = MODEL.part("sensor_sigma", S.SIZE)
_SENSOR_BIAS = MODEL.part("sensor_bias", S.SIZE)
_DELAY = MODEL.index("delay_ticks")
_GROUND_ON = MODEL.index("ground_on")
_FRICTION = MODEL.index("friction")
_CRASH_SPEED = MODEL.index("crash_speed")
_IDEAL = MODEL.part("ideal_efficiency", N_ROTORS)  # ones: the efficiencies of intact rotors
_IMU_ON = MODEL.index("imu_on")  # 1: sample the accelerometer and the rotor speeds (quad_sim.imu)
_IMU_NOISY = MODEL.index("imu_noisy")
_IMU_BIAS = MODEL.part("imu_bias", 3)
_IMU_SIGMA = MODEL.part("imu_sigma", 3)
# The true plant's change points (quad_sim.scenario, quad_sim.effects.RotorEffectsParams): each
# tick's SCHEDULE row is computed from them (plant_at), never stored per tick.
_VEHICLE_MASS = MODEL.index("vehicle_mass")  # m [kg]
_VEHICLE_INERTIA = MODEL.part("vehicle_inertia", 3)  # I_b [kg m^2]
_INITIAL_SCALES = MODEL.part("initial_scales", N_SCALES)  # s_m, s_J, c until the first event
_EFFICIENCY_BEFORE = MODEL.part("efficiency_before", N_ROTORS)
_EFFICIENCY_CHANGE = MODEL.index("efficiency_change_time")  # [s]
_EFFICIENCY_AFTER = MODEL.part("efficiency_after", N_ROTORS)
_N_EVENTS = MODEL.index("n_events")
_EVENTS = MODEL.tail("events")  # one quad_sim.scenario.EVENT after the other
_EVENT_SIZE = EVENT.size

# What the true plant is at tick k, sampled at t_k (plant_at: the body of a tick, WORK_BODY).
SCHEDULE = Packed()
SCHEDULE_MASS = SCHEDULE.index("mass")  # [kg]
SCHEDULE_INERTIA = SCHEDULE.part("inertia", 3)  # [kg m^2]
SCHEDULE_COG = SCHEDULE.part("cog", 3)  # CoG offset, body [m]
SCHEDULE_EFFICIENCY = SCHEDULE.part("efficiency", N_ROTORS)

# The mutable per-run array: the state of the effects.
WORK = Packed()
WORK_BODY = WORK.part("body", SCHEDULE.size)  # the true plant of the tick (SCHEDULE layout)
_W_SCALES = WORK.part("scales", N_SCALES)  # the scenario's scales of the tick (quad_sim.scenario)
_W_BODY_UNTIL = WORK.index("body_until")  # the first tick whose body may differ from WORK_BODY's
_W_PARAMS_CHANGED = WORK.index("params_changed")  # 1: the tick's mass or inertia differs from the last tick's
_W_ENV = WORK.part("env", ENV_SIZE)  # wind, CoG offset, plant effect of the tick: quad_sim.dynamics.derivative's env
_W_TURBULENCE = WORK.part("turbulence", N_TURBULENCE)  # Dryden filter states
_W_SCRATCH = WORK.part("turbulence_scratch", N_TURBULENCE)
_W_LAG = WORK.part("lagged_speeds", N_ROTORS)  # rotor speeds at the end of the last tick
_W_SPEEDS = WORK.part("speeds", N_ROTORS)  # rotor speeds applied over the tick
_W_WRENCH = WORK.part("ideal_wrench", 4)  # wrench of the commanded speeds (ideal rotors)
_W_NOISE = WORK.part("noise", 16)  # standard normals
_W_VELOCITY = WORK.part("velocity", 3)  # world velocity at the tick's start (the accelerometer's)
_W_RING = WORK.tail("sensor_ring")  # (delay_ticks + 1) x 12 corrupted states

# The tick kernel's outputs.
OUT = Packed()
OUT_WRENCH = OUT.part("wrench", 4)  # T, tau_roll, tau_pitch, tau_yaw the rotors applied [N, N m]
OUT_ACCEL = OUT.part("accel", 3)  # mean inertial acceleration over the tick [m/s^2]
OUT_MEASURED = OUT.part("measured", S.SIZE)  # the odometry the controllers decode, of the next tick
OUT_TRUE = OUT.part("true", S.SIZE)  # the true state of the next tick as /quad/sim/odom_true carries it
OUT_WIND = OUT.part("wind", 3)  # the wind of the tick, world [m/s]
OUT_DISTURBANCE = OUT.part("disturbance", 6)  # force, torque the scenario adds, body [N, N m] (Simulator)
OUT_SENSED = OUT.part("sensed", S.SIZE)  # the odometry of the next tick before the quaternion (what /quad/odom encodes)
OUT_SPECIFIC_FORCE = OUT.part("specific_force", 3)  # the accelerometer's sample of the next tick, body [m/s^2]
OUT_ROTOR_SPEEDS = OUT.part("rotor_speeds", N_ROTORS)  # the speeds applied over the tick [rad/s]


@kernel
def _event(model: np.ndarray, i: int) -> np.ndarray:
    """Change point i (quad_sim.scenario.EVENT layout)."""
    return model[_EVENTS + i * _EVENT_SIZE:_EVENTS + (i + 1) * _EVENT_SIZE]


@kernel
def plant_at(k: int, model: np.ndarray, work: np.ndarray) -> None:
    """Tick k's true plant into work[WORK_BODY] (SCHEDULE layout), from the change points in
    ``model``: the scales of quad_sim.scenario.MassSchedule.values (the same operations, so the same
    bits) and the rotors' efficiencies before or after their change."""
    t = k * model[_TICK_DT]
    scales = work[_W_SCALES]
    last = -1  # the last event started by t
    for i in range(int(model[_N_EVENTS])):
        if _event(model, i)[EVENT_TIME] <= t:
            last = i
    before = model[_INITIAL_SCALES] if last < 1 else _event(model, last - 1)[EVENT_SCALES]
    ramping = False
    if last < 0:
        scales[:] = before
    else:
        event = _event(model, last)
        elapsed, ramp, after = t - event[EVENT_TIME], event[EVENT_RAMP], event[EVENT_SCALES]
        if elapsed >= ramp:
            scales[:] = after
        else:
            ramping = True
            f = elapsed / ramp
            for n in range(N_SCALES):
                scales[n] = before[n] + f * (after[n] - before[n])
    body = work[WORK_BODY]
    mass = model[_VEHICLE_MASS] * scales[SCALE_MASS]
    changed = mass != body[SCHEDULE_MASS]
    body[SCHEDULE_MASS] = mass
    inertia, vehicle_inertia = body[SCHEDULE_INERTIA], model[_VEHICLE_INERTIA]
    for n in range(3):
        value = scales[SCALE_INERTIA] * vehicle_inertia[n]
        changed = changed or value != inertia[n]
        inertia[n] = value
    work[_W_PARAMS_CHANGED] = 1.0 if changed and k > 0 else 0.0
    body[SCHEDULE_COG] = scales[SCALE_COG]
    body[SCHEDULE_EFFICIENCY] = (model[_EFFICIENCY_AFTER] if t >= model[_EFFICIENCY_CHANGE]
                                 else model[_EFFICIENCY_BEFORE])
    # Until the next change point the body stays as it is: a tick at or before it (floor - 1 of
    # its time in ticks: never after the first tick it applies to) computes it again.
    until = math.inf
    if ramping:
        until = k + 1
    elif last + 1 < int(model[_N_EVENTS]):
        until = math.floor(_event(model, last + 1)[EVENT_TIME] / model[_TICK_DT]) - 1
    if t < model[_EFFICIENCY_CHANGE]:
        until = min(until, math.floor(model[_EFFICIENCY_CHANGE] / model[_TICK_DT]) - 1)
    work[_W_BODY_UNTIL] = max(until, k + 1)


@kernel
def _measured(state: np.ndarray, scratch: np.ndarray, out: np.ndarray) -> None:
    """The state as /quad/odom carries it: attitude through the quaternion."""
    for i in range(state.shape[0]):
        out[i] = state[i]
    through_quaternion(out[S.EULER], scratch)


@kernel
def _sense(k: int, state: np.ndarray, model: np.ndarray, work: np.ndarray, scratch: np.ndarray,
           out: np.ndarray) -> None:
    """The odometry of tick k's state (out: OUT_SENSED, OUT_MEASURED, OUT_TRUE)."""
    sensed, measured, true = out[OUT_SENSED], out[OUT_MEASURED], out[OUT_TRUE]
    _measured(state, scratch, true)
    if model[_SENSORS_ON] == 0.0:
        for i in range(S.SIZE):
            sensed[i] = state[i]
        for i in range(S.SIZE):
            measured[i] = true[i]
        return
    noise = work[_W_NOISE][:S.SIZE]
    if model[_SENSOR_NOISY] != 0.0:
        normals(model[_SEED], SENSORS, k, noise)
    slots = int(model[_DELAY]) + 1
    ring = work[_W_RING:_W_RING + slots * S.SIZE]
    slot = k % slots
    corrupt(state, model[_SENSOR_SIGMA], model[_SENSOR_BIAS], noise, ring[slot * S.SIZE:(slot + 1) * S.SIZE])
    if k == 0:  # before delay_ticks ticks: the first measurement
        for j in range(1, slots):
            for i in range(S.SIZE):
                ring[j * S.SIZE + i] = ring[i]
    old = (k + 1) % slots  # = (k - delay) mod slots
    for i in range(S.SIZE):
        sensed[i] = ring[old * S.SIZE + i]
    _measured(sensed, scratch, measured)


@kernel
def _wind(k: int, model: np.ndarray, work: np.ndarray, wind: np.ndarray) -> None:
    """Tick k's wind (world) into ``wind`` (3,): mean + turbulence + gust; advances the turbulence."""
    t = k * model[_TICK_DT]
    shape = gust(t, model[_GUST_START], model[_GUST_DURATION])
    for i in range(3):
        wind[i] = model[_WIND_MEAN][i] + shape * model[_GUST_AMPLITUDE][i]
    if model[_TURBULENT] == 0.0:
        return
    x = work[_W_TURBULENCE]
    c = model[_TURB_C].reshape((3, N_TURBULENCE))
    axes = model[_TURB_AXES].reshape((3, 3))
    for a in range(3):
        component = 0.0
        for j in range(N_TURBULENCE):
            component += c[a, j] * x[j]
        for i in range(3):
            wind[i] += axes[i, a] * component
    noise = work[_W_NOISE][:N_TURBULENCE]
    normals(model[_SEED], TURBULENCE, k, noise)
    advance_turbulence(x, model[_TURB_AD].reshape((N_TURBULENCE, N_TURBULENCE)),
                       model[_TURB_LQ].reshape((N_TURBULENCE, N_TURBULENCE)), noise, work[_W_SCRATCH])


@kernel
def _disturbance(state: np.ndarray, mass: float, constants: np.ndarray, env: np.ndarray,
                 applied: np.ndarray, ideal: np.ndarray, out: np.ndarray) -> None:
    """The wrench the scenario adds at the tick's start, body frame, into ``out`` (6,): the drag
    change of the wind, the rotors' departure from their command (lag, efficiency), the moment
    of the CoG offset and the plant effect's wrench."""
    u, v, w = state[6], state[7], state[8]
    ua, va, wa = air_velocity(state, env)
    d0 = drag_deceleration(u, v, w, constants, mass)
    d1 = drag_deceleration(ua, va, wa, constants, mass)
    fx, fy, fz = -mass * d1[0], -mass * d1[1], applied[0] - mass * d1[2]  # at the rotor centre
    out[0] = mass * (d0[0] - d1[0])
    out[1] = mass * (d0[1] - d1[1])
    out[2] = mass * (d0[2] - d1[2]) + applied[0] - ideal[0]
    cog = env[ENV_COG]
    cx, cy, cz = cog[0], cog[1], cog[2]
    out[3] = applied[1] - ideal[1] + fy * cz - fz * cy
    out[4] = applied[2] - ideal[2] + fz * cx - fx * cz
    out[5] = applied[3] - ideal[3] + fx * cy - fy * cx
    effect = env[ENV_EFFECT]
    for i in range(6):
        if effect[i] != 0.0:
            out[i] += effect[i]


@kernel
def _inertial_sensors(k: int, speeds: np.ndarray, state: np.ndarray, model: np.ndarray, work: np.ndarray,
                      out: np.ndarray) -> None:
    """Tick k's samples of the tick before (quad_sim.imu): OUT_SPECIFIC_FORCE, OUT_ROTOR_SPEEDS."""
    noise = work[_W_NOISE][:3]
    if model[_IMU_NOISY] != 0.0:
        normals(model[_SEED], ACCELEROMETER, k, noise)
    specific_force(state, work[_W_VELOCITY], model[_TICK_DT], model[_CONSTANTS][GRAVITY], model[_IMU_BIAS],
                   model[_IMU_SIGMA], noise, out[OUT_SPECIFIC_FORCE])
    measured = out[OUT_ROTOR_SPEEDS]
    for i in range(N_ROTORS):
        measured[i] = min(max(speeds[i], model[_SPEED_MIN]), model[_SPEED_MAX])


@kernel
def plant_tick(k: int, rotor_speeds: np.ndarray, state: np.ndarray, model: np.ndarray, work: np.ndarray,
               method: int, n_steps: int, scratch: np.ndarray, out: np.ndarray) -> int:
    """One call per tick k: wind and rotors -> wrench (OUT_WRENCH); integrate the tick (mean
    acceleration: OUT_ACCEL); ground contact; the odometry of the new state (OUT_MEASURED, OUT_TRUE,
    OUT_SENSED) and, with the IMU on, its inertial sensors (OUT_SPECIFIC_FORCE, OUT_ROTOR_SPEEDS);
    check divergence. work: the effects' state, and the true plant of tick k
    (WORK_BODY: mass, inertia, CoG, efficiencies), which the tick computes first (plant_at)."""
    if k == 0 or k >= work[_W_BODY_UNTIL]:
        plant_at(k, model, work)
    else:
        work[_W_PARAMS_CHANGED] = 0.0
    body = work[WORK_BODY]
    wrench = out[OUT_WRENCH]
    env = work[_W_ENV]
    if model[_WIND_ON] != 0.0:
        wind = env[ENV_WIND]
        _wind(k, model, work, wind)
        out[OUT_WIND] = wind
    env[ENV_COG] = body[SCHEDULE_COG]
    mixer = model[_MIXER].reshape((N_ROTORS, N_ROTORS))
    efficiency = body[SCHEDULE_EFFICIENCY]
    speeds = rotor_speeds
    if model[_LAG_ON] != 0.0:
        speeds = work[_W_SPEEDS]
        for i in range(N_ROTORS):  # the motor follows the command it can reach
            speeds[i] = min(max(rotor_speeds[i], model[_SPEED_MIN]), model[_SPEED_MAX])
        motor_lag(speeds, work[_W_LAG], model[_LAG_ALPHA], model[_LAG_MEAN], speeds)
    gyro_speed = wrench_from_rotor_speeds(speeds, model[_SPEED_MIN], model[_SPEED_MAX], mixer,
                                          model[_THRUST_COEFFICIENT], model[_SPIN], efficiency, wrench)
    constants = model[_CONSTANTS]
    mass = body[SCHEDULE_MASS]
    if model[_DISTURBED] != 0.0:
        ideal = work[_W_WRENCH]
        wrench_from_rotor_speeds(rotor_speeds, model[_SPEED_MIN], model[_SPEED_MAX], mixer,
                                 model[_THRUST_COEFFICIENT], model[_SPIN], model[_IDEAL], ideal)
        _disturbance(state, mass, constants, env, wrench, ideal, out[OUT_DISTURBANCE])
    integrate(method, state, wrench[0], wrench[1:], gyro_speed, mass, body[SCHEDULE_INERTIA],
              constants, env, model[_DT], n_steps, scratch, out[OUT_ACCEL])
    impact = 0.0
    if model[_GROUND_ON] != 0.0:
        impact = ground_contact(state, wrench[0], mass, constants[GRAVITY], model[_FRICTION], model[_TICK_DT])
    _sense(k + 1, state, model, work, scratch[0, :4], out)
    if model[_IMU_ON] != 0.0:
        _inertial_sensors(k + 1, speeds, state, model, work, out)
    for i in range(state.shape[0]):
        if not math.isfinite(state[i]):
            return _NOT_FINITE
    for i in range(N_ROTORS):
        if not math.isfinite(rotor_speeds[i]):
            return _NOT_FINITE
    if impact > model[_CRASH_SPEED]:
        return _CRASH
    if math.cos(state[3]) * math.cos(state[4]) < model[_COS_MAX_TILT]:  # R[2, 2] = cos(tilt)
        return _TILT
    if state[2] < model[_MIN_ALTITUDE]:
        return _ALTITUDE
    return FINE

class Simulator:
    """True plant state and its one-tick integration.

    Attributes: ``t`` [s] and ``k`` (current tick), ``n_ticks``, ``state`` (12, true), ``mass`` [kg] and
    ``inertia`` (3,) [kg m^2] of the last integrated tick (before the first step: those at t = 0),
    ``measured`` (12, the odometry the controllers decode: ``sensed`` through the quaternion),
    ``sensed`` (12, the corrupted, delayed state /quad/odom encodes; the true state without sensor
    effects), ``measured_true`` (12, the true state through the quaternion), and after each step:
    ``wrench`` (T, tau_roll, tau_pitch, tau_yaw) the rotors applied, ``accel_true`` (3, mean inertial
    acceleration over the tick, world) [m/s^2], ``wind`` (3, world) [m/s] and ``disturbance``
    (force, torque, body) [N, N m] of the tick (the wind's drag change, the rotors' departure from
    their command, the CoG offset's moment, the plant effect's wrench), ``params_changed``, ``status`` (running, done, diverged,
    crashed) and ``reason``; with ``imu.publish``, ``specific_force`` (3, body) [m/s^2] and
    ``rotor_speeds`` (4) [rad/s] of the tick before (quad_sim.imu; zeros before the first step).
    ``disturbed``: the scenario has wind, a CoG offset, rotor or sensor effects, or a plant effect
    (the node publishes wind, disturbance and true state only then).
    ``effect``: the plant effect (quad_sim.plant_effect_template), whose kernel writes each tick's
    wrench into ``effect_wrench`` before the tick kernel runs. The tick kernel's inputs are public
    (``model``, ``work``, ``method``, ``substeps``, ``scratch``, ``out``) so the offline lockstep can
    call the effect and :func:`plant_tick` itself.
    """

    def __init__(self, params: SimulatorParams, rates: LockstepRates) -> None:
        self.params = params
        vehicle = params.vehicle
        rotor = vehicle.rotor
        self.tick_dt = rates.tick_dt
        self.n_ticks = round(params.duration * rates.attitude_rate)
        self.substeps = params.substeps(rates)
        self.method = INTEGRATORS[params.integrator]
        speed_min, speed_max = ((rotor.speed_min, rotor.speed_max) if params.rotor_limits
                                else (0.0, math.inf))
        self.model = m = np.zeros(MODEL.size)
        m[_CONSTANTS] = plant_constants(vehicle)
        m[_MIXER] = mixer_matrix(rotor).ravel()
        m[_SPIN] = rotor.spin
        m[_THRUST_COEFFICIENT] = rotor.thrust_coefficient
        m[_SPEED_MIN] = speed_min
        m[_SPEED_MAX] = speed_max
        m[_DT] = self.tick_dt / self.substeps
        m[_COS_MAX_TILT] = math.cos(math.radians(params.max_tilt_deg))
        m[_MIN_ALTITUDE] = params.min_altitude
        m[_TICK_DT] = self.tick_dt
        m[_SEED] = params.seed
        m[_IDEAL] = 1.0
        wind, rotors, sensors, ground = params.wind, params.rotors, params.sensors, params.ground
        m[_WIND_ON] = wind.active
        m[_WIND_MEAN] = wind.mean
        m[_GUST_START], m[_GUST_DURATION] = wind.gust_start, wind.gust_duration
        m[_GUST_AMPLITUDE] = wind.gust_amplitude
        self.work = np.zeros(WORK.size + (sensors.delay_ticks + 1) * S.SIZE)
        if wind.turbulent:
            ad, lq, c, lp = dryden_discrete(wind.turbulence_sigma, wind.turbulence_length,
                                            wind.turbulence_airspeed, self.tick_dt)
            m[_TURBULENT] = 1.0
            m[_TURB_AXES] = turbulence_axes(wind.mean).ravel()
            m[_TURB_AD], m[_TURB_LQ] = ad.ravel(), lq.ravel()
            m[_TURB_C] = c.ravel()
            start = np.zeros(N_TURBULENCE)  # x_0 ~ N(0, P): stationary from t = 0
            normals(float(params.seed), TURBULENCE_START, 0, start)
            self.work[_W_TURBULENCE] = lp @ start
        if rotors.time_constant > 0.0:
            alpha = math.exp(-self.tick_dt / rotors.time_constant)
            m[_LAG_ON], m[_LAG_ALPHA] = 1.0, alpha
            m[_LAG_MEAN] = rotors.time_constant / self.tick_dt * (1.0 - alpha)
        m[_SENSORS_ON], m[_SENSOR_NOISY] = sensors.active, sensors.noisy
        m[_SENSOR_SIGMA] = sensors.sigma
        m[_SENSOR_BIAS] = sensors.bias
        m[_DELAY] = sensors.delay_ticks
        m[_GROUND_ON], m[_FRICTION], m[_CRASH_SPEED] = ground.enabled, ground.friction, ground.crash_speed
        imu = params.imu
        m[_IMU_ON], m[_IMU_NOISY], m[_IMU_BIAS], m[_IMU_SIGMA] = imu.publish, imu.noisy, imu.accel_bias, imu.accel_sigma
        scenario = params.scenario
        m[_VEHICLE_MASS], m[_VEHICLE_INERTIA] = vehicle.mass, vehicle.inertia
        schedule = MassSchedule(scenario)
        m[_INITIAL_SCALES] = schedule.initial
        m[_EFFICIENCY_BEFORE], m[_EFFICIENCY_AFTER] = rotors.efficiency, rotors.efficiency_after
        m[_EFFICIENCY_CHANGE] = rotors.change_time
        events = schedule.change_points()
        m[_N_EVENTS] = len(events)
        self.model = m = np.concatenate([m, np.ravel(events)])
        reached = events[events[:, EVENT_TIME] <= self.n_ticks * self.tick_dt]  # the events within the run
        cog = np.any(scenario.initial_cog_offset) or np.any(reached[:, EVENT_SCALES][:, SCALE_COG])
        self.effect = make_plant_effect(params.effect, params.effects, vehicle)
        self.effect_wrench = self.work[_W_ENV][ENV_EFFECT]  # the effect's kernel writes the tick's wrench here
        self.disturbed = bool(wind.active or rotors.active or sensors.active or cog or self.effect.acts)
        m[_DISTURBED] = self.disturbed
        self.scratch = np.zeros((SCRATCH_ROWS, S.SIZE))

        self.k = 0
        self.t = 0.0
        self.state = np.zeros(S.SIZE)
        self.state[S.POSITION] = params.initial_position
        self.state[S.YAW] = params.initial_yaw
        plant_at(0, self.model, self.work)
        body = self.work[WORK_BODY]
        self.mass = float(body[SCHEDULE_MASS])
        self.inertia = body[SCHEDULE_INERTIA].copy()
        self.out = np.zeros(OUT.size)  # the tick kernel's outputs
        self.wrench = self.out[OUT_WRENCH]
        self.accel_true = self.out[OUT_ACCEL]
        self.measured = self.out[OUT_MEASURED]
        self.measured_true = self.out[OUT_TRUE]
        self.wind = self.out[OUT_WIND]
        self.disturbance = self.out[OUT_DISTURBANCE]
        self.sensed = self.out[OUT_SENSED]
        self.specific_force = self.out[OUT_SPECIFIC_FORCE]
        self.rotor_speeds = self.out[OUT_ROTOR_SPEEDS]
        _sense(0, self.state, self.model, self.work, self.scratch[0, :4], self.out)
        self.params_changed = False
        self.status = RUNNING
        self.reason = ""

    def mass_at(self, k: int) -> float:
        """The true mass of tick k [kg], as the tick kernel computes it."""
        work = np.zeros(WORK.size)
        plant_at(k, self.model, work)
        return float(work[WORK_BODY][SCHEDULE_MASS])

    def odometry(self, out: np.ndarray) -> None:
        """The measured 12-state a receiver of /quad/odom decodes, into ``out`` (12,)."""
        out[:] = self.measured

    def step(self, rotor_speeds: np.ndarray) -> None:
        """Integrate [t_k, t_k+1) with ``rotor_speeds`` (4,) [rad/s] held, then advance k."""
        if self.status != RUNNING:
            raise RuntimeError(f"simulator: step() called with status '{self.status}'")
        k = self.k
        effect = self.effect
        if effect.acts:
            effect.kernel(self.t, self.state, effect.coefficients, self.effect_wrench)
        cause = plant_tick(k, rotor_speeds, self.state, self.model, self.work, self.method, self.substeps,
                           self.scratch, self.out)
        self.advanced(k + 1, cause)

    def advanced(self, k: int, cause: int) -> None:
        """Bookkeeping after ticks up to k - 1 were integrated by the tick kernel (here or in the
        offline lockstep): time, the mass and inertia of tick k - 1, status and reason."""
        last = k - 1
        self.params_changed = last > 0 and self.work[_W_PARAMS_CHANGED] != 0.0  # tick k - 1's against k - 2's
        if self.params_changed or last == 0:
            body = self.work[WORK_BODY]  # the true plant of tick k - 1, the last integrated
            self.mass = float(body[SCHEDULE_MASS])
            self.inertia[:] = body[SCHEDULE_INERTIA]
        self.k = k
        self.t = k * self.tick_dt
        if cause != FINE:
            self.status = CRASHED if cause == _CRASH else DIVERGED
            self.reason = f"tick {last} (state at t = {self.t:.3f} s): {self._cause_text(cause)}"
        elif k >= self.n_ticks:
            self.status = DONE
            self.reason = f"reached t_end = {self.t:.3f} s after {k} ticks"

    def _cause_text(self, cause: int) -> str:
        s, p = self.state, self.params
        if cause == _NOT_FINITE:
            return "non-finite state or rotor speed"
        if cause == _CRASH:
            return f"hit the ground faster than ground.crash_speed = {p.ground.crash_speed} m/s"
        if cause == _TILT:
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(s[S.ROLL]) * math.cos(s[S.PITCH])))))
            return f"tilt {tilt:.1f} deg over max_tilt_deg = {p.max_tilt_deg}"
        return f"Z = {s[S.Z]:.3f} m below min_altitude = {p.min_altitude}"
