"""What one sensor frame says about the corridor (reference 2.2, 2.4, with the 2016 bugs fixed).

Robot frame: x forward, y left, yaw counter-clockwise. A side IR pair looks sideways from
(+-a, +-b) with a = half the fore-aft spacing and b = half the lateral spacing of the faces. With the
robot yawed by psi against a straight wall, the front reading exceeds the back one by 2a*tan(psi)
on the right and falls short of it by the same on the left, so
    psi = atan((back - front) / 2a) on the left,  psi = atan((front - back) / 2a) on the right,
and the perpendicular distance from the body centre to the wall is ((front + back)/2 + b) * cos(psi).
Out-of-range readings (null on the wire, 255 cm in 2016) are "no wall", never 2.55 m."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hexwire import schemas
from hexwire.ground import Ground, ground_ahead

WALL, OPEN, UNKNOWN = "wall", "open", "unknown"
WALL_BEYOND_M = 0.15  # a wall the LIDAR sees nearer than this beyond the down IR's spot: the beam is on the wall


@dataclass(frozen=True)
class Geometry:
    tile_m: float
    ir_half_fore_aft_m: float
    ir_half_lateral_m: float
    lidar_x_m: float
    max_step_m: float = 0.08   # the gait's step for a unit walk command (motor.gait.max_step_translation)
    bar_depth_m: float = 0.10  # a bar's depth along the corridor (maze.obstacle_depth_m)
    back_reach_m: float = 0.29  # how far behind the body centre a back foot may stand while walking

    @classmethod
    def from_schemas(cls) -> "Geometry":
        r = schemas.robot()
        s = r["sensors"]
        return cls(tile_m=r["maze"]["tile_m"], ir_half_fore_aft_m=s["side_ir_fore_aft_m"] / 2,
                   ir_half_lateral_m=s["side_ir_lateral_m"] / 2, lidar_x_m=s["lidar"]["x"],
                   max_step_m=r["motor"]["gait"]["max_step_translation"],
                   bar_depth_m=r["maze"]["obstacle_depth_m"], back_reach_m=_back_reach(r))

    @property
    def lidar_at_centre_m(self) -> float:
        """LIDAR reading at a tile centre facing the wall at that tile's front edge."""
        return self.tile_m / 2 - self.lidar_x_m

    def wall_tiles(self, lidar_m: float) -> tuple[int, float]:
        """A LIDAR reading as from a tile centre: k, the whole tiles between that centre's tile and
        the wall, and how far the reading is beyond the reading k gives (negative: short of it)."""
        k = round((lidar_m - self.lidar_at_centre_m) / self.tile_m)
        return k, lidar_m - (self.lidar_at_centre_m + k * self.tile_m)


def _back_reach(robot: dict) -> float:
    """The back feet's distance behind the body centre at neutral, plus a whole step."""
    legs = robot["legs"]
    back = max(-(legs["mounts"][n]["x"] + legs["neutral_feet"][n]["x"]) for n in legs["order"])
    return back + robot["motor"]["gait"]["max_step_translation"]


@dataclass(frozen=True)
class Side:
    state: str                 # WALL, OPEN or UNKNOWN
    angle_rad: float | None    # heading against this wall, ccw positive; None unless a straight wall
    distance_m: float | None   # body centre to the wall, perpendicular


@dataclass(frozen=True)
class Perception:
    left: Side
    right: Side
    ahead: str                 # WALL or OPEN (UNKNOWN only in a hand-made Perception)
    lidar_m: float | None      # None: nothing in range (null, or the no-echo reading)
    heading_rad: float | None  # heading error against the corridor, ccw positive
    offset_m: float | None     # lateral offset from the centre line, positive = left
    obstacle: bool             # ground ahead too high to step over: taken as a wall ahead
    blank: bool = False        # every side IR and the LIDAR out of range
    bar: Ground | None = None  # a bar ahead to cross in the obstacle gait: its height and distance
    ground: Ground | None = None  # the down IR's ground ahead as read (None: out of range)

    @property
    def sees_nothing(self) -> bool:
        """No wall within sensor range anywhere: the robot is outside the maze."""
        return self.blank


_OPEN_SIDE, _UNKNOWN_SIDE, _BENT_WALL = Side(OPEN, None, None), Side(UNKNOWN, None, None), Side(WALL, None, None)


def _side(front: float | None, back: float | None, sign: float, geo: Geometry, th: dict) -> Side:
    limit = th["side_wall_m"]
    near_front = front is not None and front < limit
    near_back = back is not None and back < limit
    if not (near_front or near_back):
        return _OPEN_SIDE
    if not (near_front and near_back):
        return _UNKNOWN_SIDE
    angle = math.atan((front - back) * sign / (2 * geo.ir_half_fore_aft_m))
    distance = ((front + back) / 2 + geo.ir_half_lateral_m) * math.cos(angle)
    if abs(angle) > th["max_wall_angle_rad"]:
        return _BENT_WALL
    return Side(WALL, angle, distance)


def perceive(ranges: dict, th: dict, geo: Geometry, floor_m: float = 0.0, raised_m: float = 0.0) -> Perception:
    """A sensor_ranges message (metres, null = out of range) -> Perception, with thresholds `th`;
    floor_m: what the down IR reads on the open floor (its calibration's bias), the rise's zero;
    raised_m: how much higher than standing the body is (the obstacle gait's raise)."""
    left = _side(ranges["ir_fl"], ranges["ir_bl"], -1.0, geo, th)
    right = _side(ranges["ir_fr"], ranges["ir_br"], +1.0, geo, th)

    lidar = ranges["lidar"]
    if lidar is None or lidar < th["lidar_faulty_m"]:
        lidar = None        # invalid, or the LIDAR-Lite's 1 cm "no echo": nothing in range
        ahead, lidar_m = OPEN, None
    else:
        ahead, lidar_m = (WALL if lidar < th["front_wall_m"] else OPEN), lidar

    angles = [s.angle_rad for s in (left, right) if s.angle_rad is not None]
    if len(angles) == 2 and abs(angles[0] - angles[1]) > th["max_wall_angle_rad"]:
        angles = []
    heading = sum(angles) / len(angles) if angles else None

    half = geo.tile_m / 2
    if left.distance_m is not None and right.distance_m is not None:
        offset = (right.distance_m - left.distance_m) / 2
    elif left.distance_m is not None:
        offset = half - left.distance_m
    elif right.distance_m is not None:
        offset = right.distance_m - half
    else:
        offset = None

    ground = ground_ahead(ranges["ir_down"], raised_m=raised_m)
    bar, obstacle = _ground(ground, floor_m, lidar_m, th, geo)
    blank = lidar is None and all(ranges[k] is None for k in ("ir_fl", "ir_bl", "ir_fr", "ir_br"))
    return Perception(left, right, ahead, lidar_m, heading, offset, obstacle, blank, bar, ground)


def _ground(g: Ground | None, floor_m: float, lidar_m: float | None, th: dict,
            geo: Geometry) -> tuple[Ground | None, bool]:
    """(a bar to cross, an obstacle too high to cross) from the down IR. Its beam meets a wall
    ahead too when one is near: a rise is an obstacle only where the LIDAR sees no wall within
    WALL_BEYOND_M beyond the point the beam looks at."""
    if g is None or g.height_m - floor_m <= th["obstacle_rise_m"]:
        return None, False
    if lidar_m is not None and geo.lidar_x_m + lidar_m < g.ahead_m + WALL_BEYOND_M:
        return None, False
    if g.height_m > th["obstacle_max_m"]:
        return None, True
    return g, False


def seen_openings(seen: Perception) -> tuple:
    """(left, ahead, right): True open, False wall, None not told; an obstacle too high to cross
    is a wall ahead (a bar the obstacle gait crosses is not)."""
    as_open = {OPEN: True, WALL: False}
    ahead = WALL if seen.obstacle else seen.ahead
    return tuple(as_open.get(state) for state in (seen.left.state, ahead, seen.right.state))
