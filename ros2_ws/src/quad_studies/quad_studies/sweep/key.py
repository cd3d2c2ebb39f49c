"""A flight's key: a hash of its full parameter set (ours).

The key hashes every parameter of the closed loop after the config file and the overrides are
applied (not the file name or the override text), plus how the flight is run (offline or through
the graph). Two SPECs that reach the same parameters share keys, and editing a base config changes
the keys of every flight it feeds: resume never mixes results of different parameters.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json

from quad_msgs_py.parameters import as_tree
from quad_run.run_config import RunConfig


def parameter_set(cfg: RunConfig) -> dict:
    """{parameter set: {name: value}} of the closed loop: every node's parameters by their ROS names
    (and whatever else RunConfig holds besides the file name it came from), the scheduled changes if
    any (a flight without them keeps the key it had before schedules existed). The parameters of an
    installed implementation count too: installing one with parameters of its own changes the keys."""
    out = {f.name: as_tree(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
           if f.name not in ("source", "schedule")}
    if cfg.schedule:
        out["schedule"] = [dataclasses.asdict(change) for change in cfg.schedule]
    return out


def run_key(cfg: RunConfig, engine: str) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of the parameter set (floats as repr)."""
    text = json.dumps({"engine": engine, "parameters": parameter_set(cfg)}, sort_keys=True,
                      separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
