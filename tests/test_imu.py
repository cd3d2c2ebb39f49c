"""The plant's inertial sensors (quad_sim/imu.py): the accelerometer's specific force of the tick
before and the rotor speeds the plant applied, against hand-derived values."""
import math

import numpy as np

from conftest import CONFIG
from quad_run.run_config import load_run_config
from quad_sim.simulator import Simulator


def test_the_accelerometer_reads_the_thrust_per_true_mass_up_the_body_and_the_rotor_speeds_their_limits():
    """At rest, no drag and no torque yet: the first tick's specific force is (0, 0, b sum(w^2) / m)
    whatever the heading, plus the bias; a command above speed_max reads speed_max."""
    cfg = load_run_config(CONFIG, ["simulator.imu.publish=true", "simulator.initial_yaw=0.7",
                                   "simulator.imu.accel_bias=[0.1, -0.2, 0.3]"])
    sim, rotor = Simulator(cfg.simulator, cfg.rates), cfg.simulator.vehicle.rotor
    assert not sim.specific_force.any() and not sim.rotor_speeds.any()  # tick 0: nothing integrated yet
    speeds = np.array([1500.0, 1600.0, 1600.0, 1500.0])
    sim.step(speeds)
    thrust = rotor.thrust_coefficient * np.sum(speeds ** 2)
    np.testing.assert_allclose(sim.specific_force, [0.1, -0.2, 0.3 + thrust / sim.mass], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(sim.rotor_speeds, speeds)
    sim.step(np.array([1500.0, 1600.0, 9999.0, 0.0]))
    np.testing.assert_array_equal(sim.rotor_speeds, [1500.0, 1600.0, rotor.speed_max, rotor.speed_min])


def test_the_accelerometer_noise_has_its_sigma_per_axis_and_the_same_draws_for_the_same_seed():
    noisy = load_run_config(CONFIG, ["simulator.imu.publish=true", "simulator.imu.accel_sigma=[0.5, 0.0, 2.0]"])
    calm = load_run_config(CONFIG, ["simulator.imu.publish=true"])
    draws = []
    for _ in range(2):
        sim, clean, noise = Simulator(noisy.simulator, noisy.rates), Simulator(calm.simulator, calm.rates), []
        hover = np.full(4, math.sqrt(sim.mass * calm.simulator.vehicle.gravity
                                     / (4 * calm.simulator.vehicle.rotor.thrust_coefficient)))
        for _ in range(4000):
            sim.step(hover)
            clean.step(hover)
            noise.append(sim.specific_force - clean.specific_force)
        draws.append(np.array(noise))
    np.testing.assert_array_equal(draws[0], draws[1])
    np.testing.assert_allclose(draws[0].std(axis=0), [0.5, 0.0, 2.0], rtol=0.05)
