"""What a sensor/ranges field says: a distance measured, or none (null: out of range; the LIDAR's
no-echo value, robot.json sensors.lidar no_return_cm, which the LIDAR-Lite reports when nothing
returns: no wall that close). Viewers draw only what was measured (the console's page keeps the
same rule in console.js `rangeOf`, with the value from /api/state)."""

from __future__ import annotations

import math

from hexwire import schemas

LIDAR_NO_RETURN_M = schemas.robot()["sensors"]["lidar"]["no_return_cm"] / 100


def measured(name: str, value) -> float | None:
    """The distance in `value` of field `name`, or None when it holds no measurement."""
    if value is None or isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return None
    if name == "lidar" and value <= LIDAR_NO_RETURN_M + 1e-9:
        return None
    return float(value)
