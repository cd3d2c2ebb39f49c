"""docs/robustness.md: every position mode of the article's experiment set on every scenario preset.

presets (what is flown: discovered under config/scenarios/), flights (the offline runs), coverage
(how much of Delta_ideal and of the preset's added Delta the NN takes up), causes (what the vehicle
was doing when a run failed), __main__ (the doc's generated blocks; ``--check``).
"""
