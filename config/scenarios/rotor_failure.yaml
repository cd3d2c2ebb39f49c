# Scenario preset (docs/scenarios.md): layer it on a base preset, later file wins, e.g.
#   scripts/simulate.py --config config/paper_T10.yaml --config config/scenarios/rotor_failure.yaml
# Rotor 2 (rear left) stops at t = 20 s: no controller here flies on three rotors (each tips over or falls within 0.7 s, docs/robustness.md); at this mass the remaining rotors cannot hold a relaxed hover (docs/rotor_loss.md).
simulator:
  ros__parameters:
    scenario_name: rotor_failure
    ground:
      enabled: true
    rotors:
      change_time: 20.0          # [s]
      efficiency_after: [1.0, 0.0, 1.0, 1.0]
