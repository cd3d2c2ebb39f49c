"""Markdown of the generated blocks: numbers, tables, a flight's status and metric cells."""
from __future__ import annotations

from quad_msgs_py.run_status import DONE
from quad_studies.doc_blocks import fmt, table  # noqa: F401 (the sections import them from here)


def status_text(m: dict) -> str:
    """'done', or 'diverged at t s (cause)'."""
    if m["status"] == DONE:
        return DONE
    reason = m["reason"]
    cause = ("tilt > 80 deg" if "tilt" in reason else "Z < -0.5 m" if "min_altitude" in reason
             else reason.split(": ", 1)[-1])
    return f"**diverged** at {m['duration_s']:.2f} s ({cause})"


def metric_cells(m: dict) -> list[str]:
    return [status_text(m), fmt(m["xy_ise"], ".2f"), fmt(m["xy_ise_ref"], ".3f"),
            fmt(m["z_err_30_35"], ".3f"), fmt(m["z_err_60_65"], ".3f"), fmt(m["max_tilt_deg"], ".1f"),
            fmt(m["max_thrust_to_weight"], ".2f"), fmt(m["delta_rms_err"], ".2f"), fmt(m["delta_rms"], ".2f")]


METRIC_HEADER = ["status", "xy_ise [m^2 s]", "xy_ise_ref", "z_err_30_35 [m]", "z_err_60_65 [m]",
                 "max_tilt_deg", "max_thrust_to_weight", "delta_rms_err [m/s^2]", "delta_rms"]


def short_metrics(m: dict) -> list[str]:
    return [status_text(m), fmt(m["xy_ise"], ".2f"), fmt(m["xy_ise_ref"], ".3f"),
            fmt(m["z_err_30_35"], ".3f"), fmt(m["z_err_60_65"], ".3f"), fmt(m["max_tilt_deg"], ".1f")]


SHORT_HEADER = ["status", "xy_ise", "xy_ise_ref", "z_err_30_35", "z_err_60_65", "max_tilt_deg"]
