"""scripts/robustness.py (quad_studies.robustness): the presets it finds, the shares it reports, the
failure causes it measures, and the generated blocks of docs/robustness.md.

The full study (every experiment on every preset, minutes) is not run here; --check runs it.
"""
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_studies.doc_blocks import fill, write_or_check
from quad_studies.robustness import causes, coverage
from quad_studies.robustness.flights import fly
from quad_studies.robustness.presets import BASE, CALM, SCENARIOS, Preset, description, discover
from quad_run.run_config import load_run_config

ROOT = Path(__file__).resolve().parents[1]


def test_every_scenario_file_is_found_and_layers_on_the_base_or_on_calm():
    presets = discover()
    assert presets[0].name == CALM and presets[0].files[0] == BASE
    assert {p.name for p in presets[1:]} == {path.stem for path in SCENARIOS.glob("*.yaml")} - {CALM}
    calm = presets[0].files
    eight = load_run_config(BASE).trajectory_generator
    for p in presets:
        cfg = load_run_config(list(p.files))
        assert p.description and "\n" not in p.description
        if p.trajectory:  # flown on calm, its own reference
            assert p.files[:-1] == calm and cfg.trajectory_generator.kind != "figure_eight"
        else:  # the T = 10 s eight of the base
            assert p.files[0] == BASE and cfg.trajectory_generator == eight
    assert {p.name for p in presets if p.trajectory} >= {"hover", "circle", "lissajous", "waypoints"}


def test_a_preset_that_sets_the_trajectory_is_a_trajectory_preset_and_its_description_is_its_comment(tmp_path):
    (tmp_path / "windy.yaml").write_text("# Scenario preset (docs): header\n#   scripts/simulate.py --config a\n"
                                         "# A 3 m/s\n# wind.\nsimulator:\n  ros__parameters:\n    duration: 3.0\n")
    (tmp_path / "spin.yaml").write_text(yaml.safe_dump({"trajectory_generator": {"ros__parameters": {"kind": "circle"}}}))
    calm, windy, spin = discover(tmp_path)
    assert (calm.name, calm.files) == (CALM, (BASE,))  # no calm.yaml: the base alone
    assert (windy.name, windy.trajectory, windy.description) == ("windy", False, "A 3 m/s wind.")
    assert (spin.name, spin.trajectory, spin.files) == ("spin", True, (BASE, tmp_path / "spin.yaml"))
    assert description(tmp_path / "spin.yaml") == ""


def test_the_share_taken_up_is_one_for_an_exact_estimate_zero_for_none_and_negative_when_worse():
    rng = np.random.default_rng(3)
    d = rng.normal(size=(500, 3))
    assert coverage.taken_up(d, d) == 1.0
    assert coverage.taken_up(np.zeros_like(d), d) == 0.0
    assert coverage.taken_up(0.5 * d, d) == pytest.approx(0.75)  # residual 0.25 of the energy
    assert coverage.taken_up(-d, d) == pytest.approx(-3.0)


def test_a_flight_that_falls_with_its_rotors_at_the_limit_is_named_saturated():
    """paper.yaml's T = 1 s eight: Case I diverges within a few seconds of the eight with its rotors
    at the mixer's limits (docs/reproduction.md); pid flies it."""
    preset = Preset("t1", (ROOT / "config" / "paper.yaml",), "the printed eight", False)
    f = fly(preset, "case1")
    assert f.metrics["status"] == "diverged" and 5.0 < f.metrics["duration_s"] < 10.0
    text = causes.cause(f)
    last = f.mask(f.metrics["duration_s"] - 1.0, f.metrics["duration_s"])
    assert causes.rotor_at_limit(f, last) >= causes.SATURATED
    assert text.startswith(f"diverged at {f.metrics['duration_s']:.2f} s (") and "rotor saturation" in text
    # it lost the reference, then the attitude, and stayed so to the end
    lost, tilted = causes.lost_track_since(f), causes.tilted_since(f)
    assert 5.0 <= lost < f.metrics["duration_s"] and f"more than 0.5 m from r from {lost:.2f} s" in text
    far = np.linalg.norm(f.series.state[:, 0:3] - f.series.reference[:, 0:3], axis=1) > causes.LOST_TRACK
    assert far[f.series.t >= lost].all() and not far[f.series.t < lost][-1]
    assert tilted is None or tilted < f.metrics["duration_s"]
    hover = fly(Preset("hover", (BASE, SCENARIOS / "hover.yaml"), "", True), "pid")
    assert hover.done and causes.lost_track_since(hover) is None and causes.tilted_since(hover) is None
    assert causes.rotor_at_limit(hover, hover.mask(5.0, 65.0)) == 0.0
    assert causes.rotor_at_limit(hover, hover.mask(70.0, 80.0)) is None  # no tick there


def test_blocks_are_rewritten_between_their_markers_and_check_fails_when_out_of_date(tmp_path, capsys):
    doc = tmp_path / "doc.md"
    doc.write_text("prose\n<!-- BEGIN robustness:a -->\nold\n<!-- END robustness:a -->\nmore prose\n")
    assert write_or_check(doc, {"a": "new"}, "robustness", "scripts/robustness.py", check=True) == 1
    assert "out of date" in capsys.readouterr().err and "old" in doc.read_text()
    assert write_or_check(doc, {"a": "new"}, "robustness", "scripts/robustness.py", check=False) == 0
    assert doc.read_text() == "prose\n<!-- BEGIN robustness:a -->\nnew\n<!-- END robustness:a -->\nmore prose\n"
    assert write_or_check(doc, {"a": "new"}, "robustness", "scripts/robustness.py", check=True) == 0
    with pytest.raises(SystemExit, match="blocks without markers: \\['b'\\]"):
        fill(doc.read_text(), {"a": "x", "b": "y"}, "robustness")


def test_the_doc_lists_every_preset_the_script_finds():
    """The cheap part of --check: a preset added or removed leaves the doc out of date."""
    text = (ROOT / "docs" / "robustness.md").read_text()
    block = re.search(r"<!-- BEGIN robustness:presets -->\n(.*?)<!-- END robustness:presets -->", text, re.S).group(1)
    assert re.findall(r"^\| `(\w+)` \|", block, re.M) == [p.name for p in discover()]
    for p in discover():
        assert f"| {p.name} | " in text  # its rows in a results table
