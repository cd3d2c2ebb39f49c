"""Can the vehicle hover after losing a rotor? The relaxed hover of Mueller and D'Andrea ("Stability
and control of a quadrocopter despite the complete loss of one, two, or three propellers", ICRA
2014) for this airframe (ours: the derivation for the X frame of quad_msgs_py.rotor, with the
article's drag model).

In a relaxed hover the vehicle gives up yaw: it turns at constant body rates omega = (p, q, r) about
an axis n = omega / |omega| that stands still and vertical in the world, and its thrust, along the
body's z, carries the weight along n. With constant thrusts f_i the balances are (body frame, FLU):

    tau_f + (0, 0, -kappa sum(s_i f_i) - gamma r) = omega x J omega,   sum(f_i) n_z = m g,

tau_f = sum (y_i f_i, -x_i f_i, 0) the thrusts' moment, kappa = k / b the rotors' torque-to-thrust
ratio, s_i their spins, gamma r the air's yaw drag (eq (4): gamma = k_phi l), J the true inertia.
With rotor 2 lost, rotors 1 and 3 (one spin) at f and rotor 4 (the other) at rho f, tau_f =
-l rho f (1, 1, 0), so the roll and pitch balances give p = l rho f / (r (J_z - J_x)) and
q = -l rho f / (r (J_z - J_y)); the yaw balance and the weight fix f and r.

Left out (ours): the rotors' own angular momentum J_r (eq (4)'s omega_r term) and the air's
resistance to roll and pitch, each about 1 % of the balances they enter here.

What decides feasibility, as the paper lists it: the thrust the remaining rotors can give against
the weight, and the spin the yaw balance sets: r = -kappa (2 - rho) f / gamma, reached with the time
constant J_z / gamma. With rho = 0 (rotor 4 at its slowest, as the paper's two-propeller solution)
the moments of rotors 1 and 3 cancel and no spin is needed to hold the attitude, but their thrust
alone must carry the weight; with rho > 0 the three rotors share the weight and rotor 4's moment
must be held by the gyroscopic term omega x J omega, so by the spin.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from scipy.optimize import brentq

from quad_msgs_py.rotor import thrust_limits
from quad_msgs_py.vehicle_params import VehicleParams
from quad_run.paths import CONFIG_DIR, DOCS_DIR
from quad_run.run_config import load_run_config
from quad_studies.doc_blocks import fmt, table, write_or_check


@dataclass(frozen=True)
class RelaxedHover:
    """One equilibrium (or why there is none) of a vehicle without rotor 2."""
    rho: float  # f_4 / f: rotor 4's thrust over that of rotors 1 and 3 [-]
    weight: float  # m g [N]
    thrust_max: float  # the most the remaining rotors give at this rho [N]
    thrust: float  # f: rotors 1 and 3 [N] (nan: none within the rotors' range)
    p: float  # body rates of the hover [rad/s]
    q: float
    r: float
    n_z: float  # cos of the spin axis's angle to the body's z [-]
    spin_up_s: float  # J_z / gamma: the time constant the yaw drag gives the spin [s]

    @property
    def feasible(self) -> bool:
        return math.isfinite(self.thrust)


def relaxed_hover(vehicle: VehicleParams, mass: float, inertia: tuple[float, float, float],
                  rho: float) -> RelaxedHover:
    """The relaxed hover of ``vehicle`` without rotor 2, at the true ``mass`` [kg] and ``inertia``
    [kg m^2] (the scenario's scales applied), rotor 4 at ``rho`` (0 to 1) times rotors 1 and 3."""
    if not 0.0 <= rho <= 1.0:
        raise ValueError(f"rho = {rho}: rotor 4's share is from 0 to 1 here (its spin is the lost rotor's)")
    rotor = vehicle.rotor
    f_min, f_max = thrust_limits(rotor)
    kappa, l = rotor.torque_coefficient / rotor.thrust_coefficient, rotor.arm_offset
    gamma = vehicle.rotational_drag[2] * l  # the yaw row's air resistance of eq (4), per unit yaw rate
    jx, jy, jz = inertia
    weight = mass * vehicle.gravity
    spin_up = jz / gamma
    top = f_max  # the largest f the rotors allow (rho <= 1: rotor 4 is never the strongest)
    thrust_max = (2.0 + rho) * top

    def rates(f: float) -> tuple[float, float, float]:
        r, p, q = -kappa * (2.0 - rho) * f / gamma, 0.0, 0.0
        for _ in range(50):  # the yaw balance with p q (J_y - J_x), a few % at most for rho <= 1
            p, q = l * rho * f / (r * (jz - jx)), -l * rho * f / (r * (jz - jy))
            r = -(kappa * (2.0 - rho) * f + p * q * (jy - jx)) / gamma
        return p, q, r

    def excess(f: float) -> float:  # the weight-carrying thrust along n, less the weight
        p, q, r = rates(f)
        return (2.0 + rho) * f * abs(r) / math.sqrt(p * p + q * q + r * r) - weight

    low = max(f_min, f_min / rho) if rho > 0.0 else f_min
    if excess(top) < 0.0 or excess(low) > 0.0:
        return RelaxedHover(rho, weight, thrust_max, math.nan, math.nan, math.nan, math.nan, math.nan, spin_up)
    f = brentq(excess, low, top, xtol=1e-15, rtol=1e-13)
    p, q, r = rates(f)
    return RelaxedHover(rho, weight, thrust_max, f, p, q, r, abs(r) / math.sqrt(p * p + q * q + r * r), spin_up)


SHARES = (0.0, 0.5, 1.0)  # rho of the table: rotor 4 at its slowest, at half, as strong as 1 and 3
DOC = "rotor_loss.md"


def feasibility_table(vehicle: VehicleParams, masses: dict[str, tuple[float, float]]) -> str:
    """The relaxed hovers of ``vehicle`` for each ``masses`` entry, {label: (mass scale, inertia
    scale)}, and each share of :data:`SHARES`, as a markdown table."""
    rows = []
    for label, (mass_scale, inertia_scale) in masses.items():
        for rho in SHARES:
            h = relaxed_hover(vehicle, vehicle.mass * mass_scale, tuple(inertia_scale * j for j in vehicle.inertia), rho)
            rows.append([label, fmt(rho, ".1f"), fmt(h.weight, ".3f"), fmt(h.thrust_max, ".3f"),
                         fmt(h.thrust_max / h.weight, ".2f"), "yes" if h.feasible else "**no**",
                         fmt(h.thrust, ".3f"), fmt(rho * h.thrust if h.feasible else math.nan, ".3f"),
                         fmt(h.r, ".0f"), fmt(math.degrees(math.acos(min(1.0, h.n_z))) if h.feasible else math.nan, ".2f"),
                         fmt(h.spin_up_s, ".1f")])
    return table(["plant", "rho", "weight [N]", "most thrust [N]", "thrust / weight", "hover", "f_1 = f_3 [N]",
                  "f_4 [N]", "r [rad/s]", "spin axis to body z [deg]", "J_z / gamma [s]"], rows)


def main(argv: list[str] | None = None) -> int:
    """Write (or with --check, compare) the table of docs/rotor_loss.md for the presets' vehicle."""
    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--check", action="store_true", help="fail if the doc's table is out of date")
    args = ap.parse_args(argv)
    cfg = load_run_config([CONFIG_DIR / "paper_T10.yaml", CONFIG_DIR / "scenarios" / "rotor_failure.yaml"])
    scenario = cfg.simulator.scenario
    masses = {"before the mass step": (scenario.initial_mass_scale, scenario.initial_inertia_scale),
              "after it": (scenario.event_mass_scale[0], scenario.event_inertia_scale[0])}
    return write_or_check(DOCS_DIR / DOC, {"table": feasibility_table(cfg.simulator.vehicle, masses)},
                          "relaxed_hover", "scripts/relaxed_hover.py", args.check)
