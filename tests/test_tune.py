"""Tuning on Ray and Optuna (quad_studies.sweep.tune): the best gains as a parameter file, a study
that continues, interrupted trials, failed trials.

Each study is tiny (a few trials of 1.5 s of simulated time) on a Ray instance of its own
(tests/ray_instances.py).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from quad_run.paths import CONFIG_DIR
from quad_studies.sweep.spec import load_spec
from ray_instances import ENV, write

pytestmark = pytest.mark.slow  # starts Ray instances: not in the quick tier

TUNE = f"""configs: [{CONFIG_DIR / 'paper_T10.yaml'}]
duration: 1.5
controllers: [case1]
grid:
  simulator.scenario.initial_mass_scale: [MASS]
tune:
  metric: max_tilt_deg
  aggregate: median
  seed: 4
  params:
    position_controller.reference_model.omega_n: {{low: 3.0, high: 8.0}}
"""


def test_tuning_writes_the_best_gains_as_a_parameter_file_that_reproduces_the_best_objective(tmp_path, ray_dir):
    import csv

    from quad_launcher.graph import prepare
    from quad_offline.experiments import run_offline
    from quad_run.run_config import load_run_config
    spec = write(tmp_path, TUNE.replace("MASS", "1.0"))
    out = tmp_path / "tune"
    result = subprocess.run([sys.executable, "-m", "quad_studies.cli.tune", str(spec), "--trials", "4", "--out", str(out),
                             "--workers", "2", "--ray-temp-dir", ray_dir], capture_output=True, text=True, env=ENV)
    assert result.returncode == 0, result.stderr
    trials = list(csv.DictReader((out / "trials.csv").open()))
    assert len(trials) == 4 and all(t["state"] == "COMPLETE" for t in trials)
    assert len({t["position_controller.reference_model.omega_n"] for t in trials}) == 4
    best = min(trials, key=lambda t: float(t["objective"]))
    prepare(out / "best.yaml", [], {}, with_recorder=False)  # the launcher's own validation
    cfg = load_run_config(out / "best.yaml", ["simulator.scenario.initial_mass_scale=1.0"], duration=1.5)
    assert repr(cfg.position_controller.reference_model.omega_n) == best["position_controller.reference_model.omega_n"]
    assert cfg.position_controller.mode == "case1"
    assert repr(run_offline(cfg, None)["max_tilt_deg"]) == best["objective"]
    assert (out / "history.png").stat().st_size > 0


def tune(spec: Path, out: Path, trials: int, ray_dir: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quad_studies.cli.tune", str(spec), "--trials", str(trials), "--out",
                           str(out), "--workers", "2", "--ray-temp-dir", ray_dir], capture_output=True, text=True,
                          env=ENV, timeout=900)


def trial_rows(out: Path) -> list[dict]:
    import csv
    return list(csv.DictReader((out / "trials.csv").open()))


def test_running_the_same_tune_command_again_continues_the_study_keeping_its_finished_trials(tmp_path, ray_dir):
    spec = write(tmp_path, TUNE.replace("MASS", "1.0"))
    out = tmp_path / "tune"
    first = tune(spec, out, 2, ray_dir)
    assert first.returncode == 0, first.stderr
    kept = trial_rows(out)
    more = tune(spec, out, 4, ray_dir)
    assert more.returncode == 0, more.stderr
    assert "continuing the study" in more.stderr and "2 trials finished, 0 interrupted ones fly again, 2 new" in more.stderr
    rows = trial_rows(out)
    assert rows[:2] == kept and len(rows) == 4 and all(r["state"] == "COMPLETE" for r in rows)
    # the continued study's sampler does not draw the first trials' gains again
    assert len({r["position_controller.reference_model.omega_n"] for r in rows}) == 4
    again = tune(spec, out, 4, ray_dir)
    assert again.returncode == 0 and "4 trials finished, 0 interrupted ones fly again, 0 new" in again.stderr
    assert trial_rows(out) == rows
    other = write(tmp_path, TUNE.replace("MASS", "1.0").replace("max_tilt_deg", "xy_ise"), "other.yaml")
    refused = tune(other, out, 4, ray_dir)
    assert refused.returncode == 2 and "give another --out" in refused.stderr, refused.stderr
    assert trial_rows(out) == rows


def test_a_trial_an_interrupted_tune_left_running_flies_again_with_the_gains_it_had_drawn(tmp_path, ray_dir):
    """An interrupted run leaves its batch RUNNING in OUT/study.journal with the gains drawn; the next
    run flies those trials (same numbers, same gains) before asking new ones."""
    from quad_offline.experiments import run_offline
    from quad_run.run_config import load_run_config
    from quad_studies.sweep.tune import fingerprint, load_tune, open_study, scenario_keys, scenario_spec
    spec_file = write(tmp_path, TUNE.replace("MASS", "1.0"))
    out = tmp_path / "tune"
    spec = load_spec(spec_file)
    plan = load_tune(spec)
    study = open_study(out, plan, fingerprint(plan, scenario_keys(scenario_spec(spec, plan), plan, out)))
    omega = study.ask().suggest_float("position_controller.reference_model.omega_n", 3.0, 8.0)  # never told
    result = tune(spec_file, out, 2, ray_dir)
    assert result.returncode == 0, result.stderr
    assert "0 trials finished, 1 interrupted ones fly again, 1 new" in result.stderr
    rows = trial_rows(out)
    assert [r["trial"] for r in rows] == ["0", "1"] and all(r["state"] == "COMPLETE" for r in rows)
    assert rows[0]["position_controller.reference_model.omega_n"] == repr(omega)
    cfg = load_run_config(CONFIG_DIR / "paper_T10.yaml", ["position_controller.mode=case1",
                          "simulator.scenario.initial_mass_scale=1.0",
                          f"position_controller.reference_model.omega_n={omega!r}"], duration=1.5)
    assert rows[0]["objective"] == repr(run_offline(cfg, None)["max_tilt_deg"])


def test_a_study_journal_cut_short_by_a_full_disk_opens_again_with_every_trial_told_before(tmp_path):
    """A write cut short leaves the journal inside a line; opening the study drops that part (the
    next write would join it into a line Optuna cannot read: JSONDecodeError before the fix)."""
    from quad_studies.sweep.tune import JOURNAL, load_tune, open_study
    plan = load_tune(load_spec(write(tmp_path, TUNE.replace("MASS", "1.0"))))
    out = tmp_path / "tune"
    study = open_study(out, plan, "fingerprint")
    for value in (0.5, 0.25):
        trial = study.ask()
        trial.suggest_float("position_controller.reference_model.omega_n", 3.0, 8.0)
        study.tell(trial, value)
    journal = out / JOURNAL
    whole = journal.read_bytes()
    journal.write_bytes(whole + b'{"op_code":4,"worker_id":"a')  # the next operation, cut short
    again = open_study(out, plan, "fingerprint")
    assert [t.value for t in again.trials] == [0.5, 0.25]
    assert journal.read_bytes().startswith(whole) and journal.read_bytes().endswith(b"\n")
    trial = again.ask()  # and the study goes on
    trial.suggest_float("position_controller.reference_model.omega_n", 3.0, 8.0)
    again.tell(trial, 0.125)
    assert [t.value for t in open_study(out, plan, "fingerprint").trials] == [0.5, 0.25, 0.125]


def test_a_trial_whose_scenario_diverges_is_a_failed_trial_not_a_value(tmp_path, ray_dir):
    """At 1.4 times the mass a slow reference model sinks below min_altitude at take-off, a fast one
    climbs: each trial's state is what its flight, run here again, did."""
    import csv

    from quad_offline.experiments import run_offline
    from quad_run.run_config import load_run_config
    spec = write(tmp_path, TUNE.replace("MASS", "1.4").replace("low: 3.0, high: 8.0", "low: 5.0, high: 9.0"))
    out = tmp_path / "tune"
    result = subprocess.run([sys.executable, "-m", "quad_studies.cli.tune", str(spec), "--trials", "6", "--out", str(out),
                             "--workers", "2", "--ray-temp-dir", ray_dir], capture_output=True, text=True, env=ENV)
    assert result.returncode == 0, result.stderr
    states = []
    for trial in csv.DictReader((out / "trials.csv").open()):
        omega = trial["position_controller.reference_model.omega_n"]
        cfg = load_run_config(CONFIG_DIR / "paper_T10.yaml", ["position_controller.mode=case1",
                              "simulator.scenario.initial_mass_scale=1.4",
                              f"position_controller.reference_model.omega_n={omega}"], duration=1.5)
        status = run_offline(cfg, None)["status"]
        assert trial["state"] == ("COMPLETE" if status == "done" else "FAIL"), (omega, status)
        assert (trial["objective"] == "") == (status != "done")
        states.append(trial["state"])
    assert {"COMPLETE", "FAIL"} <= set(states)
