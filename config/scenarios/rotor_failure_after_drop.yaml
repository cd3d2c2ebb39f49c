# Scenario preset (docs/scenarios.md): layer it on a base preset, later file wins, e.g.
#   scripts/simulate.py --config config/paper_T10.yaml --config config/scenarios/rotor_failure_after_drop.yaml
# Rotor 2 (rear left) stops at t = 40 s, after the base preset's mass step at 35 s: the vehicle of docs/rotor_loss.md that can hold the two-rotor relaxed hover (1.06 times its weight); RK4 steps, as the explicit Euler step grows any state rotating at the spin.
simulator:
  ros__parameters:
    scenario_name: rotor_failure_after_drop
    integrator: rk4
    ground:
      enabled: true
    rotors:
      change_time: 40.0          # [s]
      efficiency_after: [1.0, 0.0, 1.0, 1.0]
