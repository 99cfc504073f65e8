"""The ground ahead (the 2016 requirement 18) from the down IR's reading: how high above the floor
what its beam meets is, and how far ahead of the body centre. Pure; the edge publishes it
(`sensor/ground`) and the brain reads it.

The down IR (schemas/robot.json `sensors.ir.down`) sits `z` above the coxa-joint plane and looks
ahead, `pitch` below horizontal; standing, that plane is -`legs.grounded_height` above the floor.
A reading r meets something (mount height - r sin(pitch)) above the floor, (x + r cos(pitch))
ahead of the body centre. The body's own tilt and a body raised by a foot on a bar are not known
here: the standing height is taken, plus `raised_m` when the caller knows the body stands higher
(the obstacle gait's `motor.gait.obstacle_body_raise`, from its next step on)."""

from __future__ import annotations

import math
from typing import NamedTuple

from hexwire import schemas


class Ground(NamedTuple):
    height_m: float  # of what the beam meets, above the floor
    ahead_m: float   # of the body centre, along its heading


class DownIr(NamedTuple):
    """The down IR's place: x ahead of the body centre, height above the floor standing, pitch."""
    x_m: float
    height_m: float
    pitch_rad: float

    @classmethod
    def from_robot(cls, robot: dict) -> "DownIr":
        s = robot["sensors"]["ir"]["down"]
        return cls(float(s["x"]), float(s["z"]) - float(robot["legs"]["grounded_height"]), float(s["pitch"]))


DOWN_IR = DownIr.from_robot(schemas.robot())
OBSTACLE_RAISE_M = float(schemas.robot()["motor"]["gait"]["obstacle_body_raise"])


def ground_ahead(ir_down_m: float | None, cfg: DownIr = DOWN_IR, raised_m: float = 0.0) -> Ground | None:
    """The ground the down IR's reading (sensor/ranges `ir_down`, metres) says is ahead; None when
    it read nothing (null: out of range, the height is unknown, never 0)."""
    if ir_down_m is None:
        return None
    if isinstance(ir_down_m, bool) or not isinstance(ir_down_m, (int, float)) \
            or not math.isfinite(ir_down_m) or ir_down_m < 0:
        raise ValueError(f"ir_down {ir_down_m!r}: must be a distance in metres (a finite number, 0 or more) or None")
    r = float(ir_down_m)
    return Ground(cfg.height_m + raised_m - r * math.sin(cfg.pitch_rad), cfg.x_m + r * math.cos(cfg.pitch_rad))
