"""quad_sim.simulator: one tick of the plant, its reports (accel_true, params, status) and parameters."""
import dataclasses
import math

import numpy as np
import pytest

from quad_msgs_py.parameters import ParameterError, flatten, from_flat
from quad_msgs_py import state as S
from quad_msgs_py.kinematics import rotation_matrix
from quad_sim.effects import RotorEffectsParams
from quad_sim.scenario import MassSchedule, ScenarioParams
from quad_msgs_py.rates import LockstepRates
from quad_msgs_py.run_status import DIVERGED, DONE, RUNNING
from quad_sim.simulator import (SCHEDULE_COG, SCHEDULE_EFFICIENCY, SCHEDULE_INERTIA, SCHEDULE_MASS, WORK, WORK_BODY,
                                Simulator, SimulatorParams, plant_at)
from quad_msgs_py.vehicle_params import VehicleParams

B = SimulatorParams().vehicle.rotor.thrust_coefficient
G = SimulatorParams().vehicle.gravity

RATES = LockstepRates()  # the article's 1 kHz lockstep


def hover_speeds(mass):
    return np.full(4, math.sqrt(mass * G / (4 * B)))


def inertial_velocity(x):
    r = np.empty((3, 3))
    rotation_matrix(x[S.ROLL], x[S.PITCH], x[S.YAW], r)
    return r @ x[S.BODY_VELOCITY], r


def test_hovers_in_place_with_the_true_mass_and_starts_where_told():
    sim = Simulator(SimulatorParams(initial_position=(0.5, -1.0, 2.0), initial_yaw=0.7), RATES)
    assert sim.mass == pytest.approx(1.2 * 0.063) and sim.status == RUNNING and sim.n_ticks == 65000
    np.testing.assert_allclose(sim.inertia, 1.2 * np.array(SimulatorParams().vehicle.inertia))
    start = sim.state.copy()
    for _ in range(200):
        sim.step(hover_speeds(sim.mass))
    assert not sim.params_changed
    np.testing.assert_allclose(sim.state, start, atol=1e-12)
    assert sim.k == 200 and sim.t == pytest.approx(0.2)
    np.testing.assert_allclose(sim.wrench, [sim.mass * G, 0.0, 0.0, 0.0], atol=1e-15)


def test_done_at_t_end():
    sim = Simulator(SimulatorParams(duration=0.01), RATES)
    speeds = hover_speeds(sim.mass)
    for _ in range(9):
        sim.step(speeds)
        assert sim.status == RUNNING
    sim.step(speeds)
    assert sim.status == DONE and sim.k == sim.n_ticks == 10 and sim.t == pytest.approx(0.01)
    assert "0.010" in sim.reason
    with pytest.raises(RuntimeError):
        sim.step(speeds)


def test_diverged_on_a_non_finite_rotor_speed():
    sim = Simulator(SimulatorParams(), RATES)
    sim.step(hover_speeds(sim.mass))
    speeds = hover_speeds(sim.mass)
    speeds[2] = math.nan
    sim.step(speeds)
    assert sim.status == DIVERGED
    assert "tick 1" in sim.reason and "0.002" in sim.reason and "non-finite" in sim.reason


def test_diverged_on_a_tilt_over_the_limit():
    sim = Simulator(SimulatorParams(max_tilt_deg=10.0, initial_position=(0.0, 0.0, 1.0)), RATES)
    speeds = hover_speeds(sim.mass)
    speeds[[1, 2]] *= 1.05  # left rotors (2, 3) harder: positive roll, until over 10 deg
    roll = []
    while sim.status == RUNNING and sim.k < 2000:
        sim.step(speeds)
        roll.append(sim.state[S.ROLL])
    assert sim.status == DIVERGED and "tilt" in sim.reason and f"tick {sim.k - 1}" in sim.reason
    assert math.degrees(roll[-1]) > 10.0 > math.degrees(roll[-2]) > 0.0


def test_diverged_below_the_minimum_altitude_in_free_fall():
    no_drag = VehicleParams(drag_coefficients=(0.0, 0.0, 0.0))
    sim = Simulator(SimulatorParams(min_altitude=-0.5, initial_position=(0.0, 0.0, 0.0), vehicle=no_drag), RATES)
    idle = np.zeros(4)  # clamped to speed_min: a little thrust
    while sim.status == RUNNING:
        sim.step(idle)
    assert sim.status == DIVERGED and "min_altitude" in sim.reason
    a = G - 4 * B * 372.0 ** 2 / sim.mass  # net downward acceleration at idle
    assert sim.t == pytest.approx(math.sqrt(2 * 0.5 / a), abs=2e-3)


@pytest.mark.parametrize("integrator,physics_dt", [("euler", 0.001), ("euler", 0.00025), ("rk4", 0.0005)])
def test_accel_true_is_the_finite_difference_of_the_inertial_velocity(integrator, physics_dt):
    sim = Simulator(SimulatorParams(integrator=integrator, physics_dt=physics_dt), RATES)
    sim.state[S.EULER] = (0.2, -0.15, 0.9)
    sim.state[S.BODY_VELOCITY] = (1.5, -0.8, 0.4)
    sim.state[S.BODY_RATES] = (0.5, 0.3, -0.2)
    speeds = np.array([2100.0, 1900.0, 2000.0, 2050.0])
    v0, r0 = inertial_velocity(sim.state)
    sim.step(speeds)
    v1, _ = inertial_velocity(sim.state)
    np.testing.assert_allclose(sim.accel_true, (v1 - v0) / 1e-3, rtol=1e-10)
    # Physics to O(dt): gravity + thrust along body z over the true mass + drag, in the world frame.
    vb = np.array([1.5, -0.8, 0.4])
    p = sim.params.vehicle
    drag = -np.array(p.drag_coefficients) * p.air_density * np.array(p.drag_areas) * vb * np.abs(vb) / 2
    expected = np.array([0.0, 0.0, -G]) + r0 @ (np.array([0.0, 0.0, sim.wrench[0]]) + drag) / sim.mass
    np.testing.assert_allclose(sim.accel_true, expected, atol=0.02)
    assert abs(sim.accel_true[0]) > 0.5  # tilted thrust: a real horizontal acceleration


def test_mass_schedule_changes_the_plant_on_its_tick():
    scenario = ScenarioParams(event_time=(0.005,), event_mass_scale=(1.0,), event_inertia_scale=(0.5,),
                              event_ramp=(0.0,))
    sim = Simulator(SimulatorParams(scenario=scenario), RATES)
    speeds = hover_speeds(sim.mass)
    changed, climb = [], []
    for _ in range(8):
        sim.step(speeds)
        changed.append(sim.params_changed)
        climb.append(sim.accel_true[2])
    assert changed == [False] * 5 + [True] + [False] * 2
    assert sim.mass == pytest.approx(0.063)
    np.testing.assert_allclose(sim.inertia, 0.5 * np.array(sim.params.vehicle.inertia))
    # From its tick on, the lighter vehicle climbs with the old hover thrust: T/m - g (from rest).
    np.testing.assert_allclose(climb[:5], 0.0, atol=1e-12)
    assert climb[5] == pytest.approx(1.2 * G - G, rel=1e-12)


def test_ideal_rotors_are_not_clamped():
    fast = np.full(4, 3000.0)
    clamped, ideal = Simulator(SimulatorParams(), RATES), Simulator(SimulatorParams(rotor_limits=False), RATES)
    clamped.step(fast)
    ideal.step(fast)
    assert clamped.wrench[0] == pytest.approx(4 * B * 2630.7 ** 2)
    assert ideal.wrench[0] == pytest.approx(4 * B * 3000.0 ** 2)


def test_odometry_passes_the_attitude_through_the_quaternion():
    sim = Simulator(SimulatorParams(initial_yaw=4.0), RATES)
    sim.state[S.BODY_VELOCITY] = (0.1, 0.2, 0.3)
    sim.step(hover_speeds(sim.mass))
    odom = np.empty(S.SIZE)
    sim.odometry(odom)
    assert odom[S.YAW] == pytest.approx(4.0 - 2 * math.pi, abs=1e-12)
    assert sim.state[S.YAW] == pytest.approx(4.0)
    np.testing.assert_array_equal(np.delete(odom, S.EULER), np.delete(sim.state, S.EULER))


def test_validate_physics_dt_must_divide_the_tick():
    values = flatten(SimulatorParams())
    assert from_flat(SimulatorParams, {**values, "physics_dt": 0.00025}, "simulator").substeps(RATES) == 4
    with pytest.raises(ParameterError) as err:
        from_flat(SimulatorParams, {**values, "physics_dt": 0.0003}, "simulator").substeps(RATES)
    assert err.value.name == "physics_dt"
    with pytest.raises(ParameterError) as err:
        from_flat(SimulatorParams, {**values, "scenario.event_ramp": [0.0, 1.0]}, "simulator")
    assert err.value.name == "scenario.event_ramp"
    with pytest.raises(ParameterError) as err:
        from_flat(SimulatorParams, {**values, "integrator": "leapfrog"}, "simulator")
    assert "euler | rk4" in str(err.value)


def test_the_tick_kernel_takes_each_ticks_plant_from_the_change_points_bit_for_bit():
    """plant_at computes a tick's mass, inertia, CoG and rotor efficiencies from the scenario's
    change points; they equal quad_sim.scenario.MassSchedule.values and the rotor change at every
    tick of ramps, steps and a rotor fault, to the bit."""
    scenario = ScenarioParams(event_time=(0.0105, 0.03, 0.0391), event_mass_scale=(1.0, 0.8, 1.3),
                              event_inertia_scale=(1.1, 0.9, 1.0), event_ramp=(0.0133, 0.0, 0.0047),
                              event_cog_offset=(0.0, 0.0, 0.0, 0.01, -0.002, 0.0, 0.003, 0.0, 0.001))
    rotors = RotorEffectsParams(change_time=0.0207, efficiency_after=(1.0, 0.7, 1.0, 0.0))
    params = dataclasses.replace(SimulatorParams(), duration=0.05, scenario=scenario, rotors=rotors)
    sim = Simulator(params, LockstepRates())
    schedule, vehicle, work = MassSchedule(scenario), params.vehicle, np.zeros(WORK.size)
    for k in range(sim.n_ticks + 1):
        t = k * sim.tick_dt
        s_m, s_j, *cog = schedule.values(t)
        plant_at(k, sim.model, work)
        body = work[WORK_BODY]
        assert body[SCHEDULE_MASS] == vehicle.mass * s_m
        assert body[SCHEDULE_INERTIA].tolist() == [s_j * i for i in vehicle.inertia]
        assert body[SCHEDULE_COG].tolist() == cog
        expected = rotors.efficiency_after if t >= rotors.change_time else rotors.efficiency
        assert body[SCHEDULE_EFFICIENCY].tolist() == list(expected)
    for k in range(sim.n_ticks):  # the tick kernel, which computes the body only where it can change
        sim.step(np.full(4, 1500.0))
        plant_at(k, sim.model, work)
        assert sim.work[WORK_BODY].tolist() == work[WORK_BODY].tolist(), k
