"""The run table as validated, keyed tasks (ours): every flight's full configuration is built and
checked in the driver before any flight, so a bad combination is refused up front."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from quad_msgs_py.parameters import ConfigError, ParameterError
from quad_run.run_config import load_run_config
from quad_studies.sweep.flight import FlightTask
from quad_studies.sweep.key import run_key
from quad_studies.sweep.sampling import run_table
from quad_studies.sweep.spec import SpecError, SweepSpec


def cell(value: Any) -> Any:
    """An axis value as a results cell: a scalar as it is, a vector (simulator.wind.mean, ...) as
    its JSON text, so the table stays one of scalars (CSV, grouping in the report)."""
    return json.dumps(value) if isinstance(value, (list, tuple)) else value


def plan(spec: SweepSpec, engine: str, out: Path, extra: tuple[str, ...] = ()) -> list[FlightTask]:
    """One task per flight of ``spec`` (``extra``: overrides after the SPEC's, as tune.py's trial
    parameters); raises SpecError naming the flight and the problem."""
    tasks: list[FlightTask] = []
    seen: dict[str, int] = {}
    for flight in run_table(spec):
        overrides = (*flight.overrides(spec), *extra)
        where = f"flight {flight.index} ({flight.controller}, {flight.config.name}, {flight.values})"
        try:
            cfg = load_run_config(flight.config, overrides, spec.duration)
        except (ConfigError, ParameterError) as exc:
            raise SpecError(f"{where}: {exc}") from None
        key = run_key(cfg, engine)
        if key in seen:
            raise SpecError(f"{where}: the same parameters as flight {seen[key]} (an axis lists a value twice?)")
        seen[key] = flight.index
        identity = {"key": key, "index": flight.index, "controller": flight.controller,
                    "config": flight.config.name, **{name: cell(v) for name, v in flight.values.items()},
                    "repeat": flight.repeat}
        tasks.append(FlightTask(key, identity, cfg, engine, str(flight.config), overrides,
                                str((out / "flights" / key).resolve())))
    return tasks
