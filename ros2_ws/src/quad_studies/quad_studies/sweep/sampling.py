"""The run table of a SPEC: grid x samples x repeats, for every base config and controller (ours).

Grid axes give every combination of their lists; sampled axes give ``count`` points drawn once
(uniform at random, or a Latin hypercube: each axis cut into ``count`` equal strata, one point
in each, strata paired by independent permutations) from the SPEC's seed, so every controller and
every grid point flies the same sampled scenarios; repeats give each point ``count`` seeds.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quad_studies.sweep.spec import Sampling, SweepSpec, override


@dataclass(frozen=True)
class Flight:
    """One row of the run table."""
    index: int  # position in the table (the results table's order)
    config: Path  # base parameter file
    controller: str  # name from the SPEC
    values: dict[str, Any]  # axis name -> value (the seed parameter included)
    repeat: int  # 0 .. repeats.count - 1

    def overrides(self, spec: SweepSpec) -> list[str]:
        """The ``--set`` list of this flight: common, controller, then the axes."""
        return [*spec.common, *spec.controllers[self.controller],
                *(override(name, value) for name, value in self.values.items())]


def unit_points(sampling: Sampling) -> np.ndarray:
    """(count, n_axes) points in [0, 1): random or Latin hypercube, from ``sampling.seed``."""
    rng = np.random.default_rng(sampling.seed)
    n, d = sampling.count, len(sampling.axes)
    if sampling.method == "random":
        return rng.random((n, d))
    strata = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
    return (strata + rng.random((n, d))) / n


def sampled_values(sampling: Sampling | None) -> list[dict[str, float]]:
    """The sampled points as {axis: value} (one empty point without sampled axes)."""
    if sampling is None:
        return [{}]
    lows = np.array([lo for lo, _ in sampling.axes.values()])
    highs = np.array([hi for _, hi in sampling.axes.values()])
    points = lows + unit_points(sampling) * (highs - lows)
    return [{name: float(v) for name, v in zip(sampling.axes, row)} for row in points]


def run_table(spec: SweepSpec) -> list[Flight]:
    """Every flight of ``spec``, in a fixed order (config, controller, grid, sample, repeat)."""
    grid = [dict(zip(spec.grid, combo)) for combo in itertools.product(*spec.grid.values())]
    samples = sampled_values(spec.sampling)
    rep = spec.repeats
    flights: list[Flight] = []
    for config, controller, point, sample, repeat in itertools.product(
            spec.configs, spec.controllers, grid, samples, range(rep.count)):
        seed = {rep.param: rep.seed + repeat} if rep.param else {}
        flights.append(Flight(len(flights), config, controller, {**point, **sample, **seed}, repeat))
    return flights
