"""quad_sim.scenario: the mass / inertia schedule (steps, ramps) and its parameter checks."""
import pytest

from quad_msgs_py.parameters import ParameterError
from quad_sim.scenario import MassSchedule, ScenarioParams


def test_default_is_the_articles_section_3_3():
    s = MassSchedule(ScenarioParams())
    assert s.scales(0.0) == (1.2, 1.2)
    assert s.scales(34.999) == (1.2, 1.2)
    assert s.scales(35.0) == (1.0, 1.0)
    assert s.scales(65.0) == (1.0, 1.0)


def test_step_and_ramp_events():
    """A spraying ramp 1.2 -> 1.0 over [10, 14) s, then a cargo drop to 0.8 (mass only) at 20 s."""
    p = ScenarioParams(event_time=(10.0, 20.0), event_mass_scale=(1.0, 0.8),
                       event_inertia_scale=(1.1, 1.1), event_ramp=(4.0, 0.0))
    p.validate("simulator")
    s = MassSchedule(p)
    assert s.scales(9.99) == (1.2, 1.2)
    assert s.scales(10.0) == (1.2, 1.2)
    m, j = s.scales(11.0)
    assert m == pytest.approx(1.2 - 0.25 * 0.2) and j == pytest.approx(1.2 - 0.25 * 0.1)
    m, j = s.scales(13.0)
    assert m == pytest.approx(1.2 - 0.75 * 0.2) and j == pytest.approx(1.2 - 0.75 * 0.1)
    assert s.scales(14.0) == (1.0, 1.1)
    assert s.scales(19.999) == (1.0, 1.1)
    assert s.scales(20.0) == (0.8, 1.1)


def test_no_events_keeps_the_initial_scales():
    p = ScenarioParams(initial_mass_scale=0.9, event_time=(), event_mass_scale=(),
                       event_inertia_scale=(), event_ramp=())
    p.validate("simulator")
    assert MassSchedule(p).scales(100.0) == (0.9, 1.2)


@pytest.mark.parametrize("changes,name", [
    (dict(event_mass_scale=(1.0, 0.5)), "scenario.event_mass_scale"),
    (dict(event_ramp=()), "scenario.event_ramp"),
    (dict(event_time=(30.0, 20.0), event_mass_scale=(1.0, 1.0), event_inertia_scale=(1.0, 1.0),
          event_ramp=(0.0, 0.0)), "scenario.event_time"),
    (dict(event_time=(10.0, 12.0), event_mass_scale=(1.0, 1.0), event_inertia_scale=(1.0, 1.0),
          event_ramp=(5.0, 0.0)), "scenario.event_time"),  # the next event starts inside the ramp
])
def test_validate_names_the_offending_parameter(changes, name):
    p = ScenarioParams(**changes)
    with pytest.raises(ParameterError) as err:
        p.validate("simulator", prefix="scenario.")
    assert err.value.name == name and "simulator" in str(err.value)
