"""The NN's learning options in flight (docs/learning.md): what each claims, on the calm eight."""
import re

import numpy as np
import pytest

from quad_offline.closed_loop import ClosedLoop
from quad_run.paths import DOCS_DIR
from quad_run.run_config import load_run_config
from quad_studies import learning
from quad_studies.robustness.presets import discover

OPTIONS = {o.name: o for o in learning.OPTIONS}


@pytest.fixture(scope="module")
def calm():
    return discover()[0]


@pytest.fixture(scope="module")
def flown(calm):
    names = ("article", "e-modification", "Gamma_w = 100")
    return ({name: learning.fly(calm, OPTIONS[name]) for name in names},
            {name: learning.fly(calm, OPTIONS[name], frozen_at=learning.FROZEN_AT) for name in names})


def test_ten_times_the_articles_rate_follows_delta_with_r2_above_0_8_before_and_after_the_drop(flown):
    live, _ = flown
    fast, article = live["Gamma_w = 100"], live["article"]
    drop = fast.cfg.simulator.scenario.event_time[0]
    for window in ((5.0, drop), (drop, 65.0)):
        assert min(learning.axis_r_squared(fast, *window)) >= 0.8
        assert max(learning.axis_r_squared(article, *window)) < 0.5  # the article's quarter amplitude
    assert fast.metrics["tracking.position_rms"] <= article.metrics["tracking.position_rms"]


def test_with_its_weights_held_no_option_keeps_its_r2_it_follows_delta_in_time_not_as_a_function(flown):
    live, held = flown
    drop = held["article"].cfg.simulator.scenario.event_time[0]
    for name, f in held.items():
        assert max(learning.axis_r_squared(f, learning.FROZEN_AT, drop)) < 0.1, name
        assert min(learning.axis_r_squared(live[name], learning.FROZEN_AT, drop)) > 0.2, name


def test_the_e_modification_leaves_less_steady_z_error_than_the_sigma_modification(flown):
    live, _ = flown
    sigma, e = live["article"].metrics, live["e-modification"].metrics
    for window in ("z_err_30_35", "z_err_60_65"):
        assert abs(e[window]) < 0.5 * abs(sigma[window])


def test_projection_holds_every_column_of_w_within_its_bound_through_a_flight(calm):
    def final_w(*overrides: str) -> np.ndarray:
        loop = ClosedLoop(load_run_config(list(calm.files), ["position_controller.mode=case1", *overrides],
                                          duration=20.0))
        assert loop.run().status == "done"
        return loop.position.ws["w"]
    free = np.linalg.norm(final_w(), axis=0)
    bound = 0.5 * free.max()  # the article's weights need more than this
    held = np.linalg.norm(final_w(f"position_controller.nn.w_bound={bound}"), axis=0)
    assert np.all(held <= bound * (1.0 + 1e-3)) and free.max() > 1.9 * bound



def test_the_pages_table_of_options_is_the_studys():
    """The flights' tables need the study (scripts/learning.py --check, about 45 s); the options' not."""
    doc = (DOCS_DIR / learning.DOC).read_text()
    block = re.search(r"<!-- BEGIN learning:options -->\n(.*?)\n<!-- END learning:options -->", doc, re.S)
    assert block is not None and block[1] == learning.options_table()
