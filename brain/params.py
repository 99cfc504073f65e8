"""The brain's parameters: PID gains, perception thresholds and motion settings.

The payload of `hex/<r>/params/brain` (schemas/zenoh/params_brain.schema.json). A parameter file
holds every group and every field; a change (a put) holds only what it changes and is merged onto
the parameters in force, then the merged whole is validated, so a bad value is refused with the
reason and nothing of the change is applied."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from hexwire import schemas
from hexwire.jsonfile import read_json_file

SCHEMA = "params_brain"
DEFAULT_FILE = Path(__file__).resolve().parent / "params.json"
GROUPS = ("offset_pid", "heading_pid", "thresholds", "motion")


class ParamError(ValueError):
    """A parameter file or change that is refused; the message says which field and why."""


def _group_fields(group: str) -> list[str]:
    return list(schemas.load(f"zenoh/{SCHEMA}.schema.json")["properties"][group]["properties"])


def _check_complete(params: dict) -> None:
    for group in GROUPS:
        if group not in params:
            raise ParamError(f"params: group '{group}' is missing")
        missing = [f for f in _group_fields(group) if f not in params[group]]
        if missing:
            raise ParamError(f"params: field '{group}.{missing[0]}' is missing")


def _check_sense(params: dict) -> None:
    """Relations a JSON Schema cannot state."""
    th = params["thresholds"]
    if th["lidar_stop_m"] >= th["front_wall_m"]:
        raise ParamError(f"params: field 'thresholds.lidar_stop_m': {th['lidar_stop_m']} must be below "
                         f"thresholds.front_wall_m ({th['front_wall_m']})")
    if th["lidar_faulty_m"] >= th["lidar_stop_m"]:
        raise ParamError(f"params: field 'thresholds.lidar_faulty_m': {th['lidar_faulty_m']} must be below "
                         f"thresholds.lidar_stop_m ({th['lidar_stop_m']})")


def validate(params: Any) -> dict:
    """A complete parameter set, or ParamError naming the first bad field."""
    try:
        schemas.validate(SCHEMA, params)
    except schemas.MessageError as exc:
        raise ParamError(str(exc)) from None
    _check_complete(params)
    _check_sense(params)
    return params


def load(path: str | Path | None = None) -> dict:
    """Read and validate a parameter file (brain/params.json when path is None)."""
    path = Path(path) if path is not None else DEFAULT_FILE
    params = read_json_file(path, "params file", ParamError)
    try:
        return validate(params)
    except ParamError as exc:
        raise ParamError(f"params file {path}: {exc}") from None


# fields earlier versions had, by group: a recording made then holds them
RETIRED = {"thresholds": ("obstacle_down_m",)}


def from_older(params: dict) -> dict:
    """Parameters a recording of an earlier version holds, as this version takes them: retired fields
    dropped, fields added since then at their defaults (brain/params.json). Left alone otherwise:
    validate() still judges the result."""
    out = copy.deepcopy(params)
    defaults = load()
    for group in GROUPS:
        if isinstance(out.get(group), dict):
            for name in RETIRED.get(group, ()):
                out[group].pop(name, None)
            for name, value in defaults[group].items():
                out[group].setdefault(name, value)
    return out


def forbid_obstacle_gait(params: dict) -> dict:
    """`--no-obstacle-gait`: the parameters with motion.obstacle_gait off (the brain never engages it)."""
    out = copy.deepcopy(params)
    out["motion"]["obstacle_gait"] = False
    return out


def merge(current: dict, change: Any) -> dict:
    """The parameters after `change` (a partial params_brain payload); `current` is not modified.
    Raises ParamError with the reason when the change or its result is invalid."""
    if not isinstance(change, dict):
        raise ParamError(f"params: a change must be a JSON object, not {type(change).__name__}")
    try:
        schemas.validate(SCHEMA, change)
    except schemas.MessageError as exc:
        raise ParamError(str(exc)) from None
    merged = copy.deepcopy(current)
    for group in GROUPS:
        if group in change:
            merged[group].update(change[group])
    merged["stamp_ns"], merged["seq"] = change["stamp_ns"], change["seq"]
    return validate(merged)
