"""Our messages as Foxglove messages: pure, no I/O, time comes in (the caller's log time).

What Foxglove's 3D panel shows of a run, in two frames: `world` (the simulator's truth frame of
DESIGN.md: origin at the maze's south-west corner, x east, y north, z up, metres) and `base_link`
(the robot: x forward, y left, origin at the body centre; schemas/robot.json's robot frame).

| our message | Foxglove topic | Foxglove schema |
|---|---|---|
| `sim/truth` | `/foxglove/<r>/tf` | `foxglove.FrameTransform` world -> base_link |
| `sensor/ranges` | `/foxglove/<r>/rays` | `foxglove.SceneUpdate`: one line per IR/LIDAR range that is not null, from its mounting in robot.json, in base_link |
| (the first message, then every SCENE_EVERY_NS) | `/foxglove/<r>/scene` | `foxglove.SceneUpdate`: the maze walls in world (when the maze is known), the robot's footprint and heading in base_link |

The ranges as numbers are our own JSON channel `hex/<r>/sensor/ranges` (Foxglove plots JSON
fields); the regulation likewise `hex/<r>/brain/regulation`.

Messages are the SDK's own classes (`foxglove.messages`, protobuf; `.encode()` and
`.get_schema()`), written to MCAP by mcap_log.py and sent live by `hexwire foxglove`. Every
Foxglove message's `timestamp` is the time given (the log time), so transforms and entities line
up on the one clock a player shows."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)

from hexwire import schemas
from hexwire.ranges import measured

PREFIX = "/foxglove/"        # every Foxglove topic; no hexwire key begins so (hex/<r>/...)
WORLD = "world"
BASE_LINK = "base_link"
SCENE_EVERY_NS = 5 * 10**9   # the scene again, so a player that seeks finds the walls near by
WALL_HEIGHT_M = 0.20
WALL_THICKNESS_M = 0.02
RAY_THICKNESS_M = 0.008
SENSOR_Z_M = 0.05            # the level beams' height above the ground drawn (robot.json gives x, y, yaw)
RANGES = ("ir_fl", "ir_fr", "ir_bl", "ir_br", "ir_down", "lidar")
RAY_COLOURS = {"ir_fl": (1.0, 0.55, 0.0), "ir_bl": (1.0, 0.8, 0.2), "ir_fr": (0.2, 0.7, 1.0),
               "ir_br": (0.5, 0.85, 1.0), "ir_down": (0.7, 0.3, 1.0), "lidar": (1.0, 0.1, 0.1)}


def topic(robot: str, what: str) -> str:
    return f"{PREFIX}{robot}/{what}"


def is_foxglove_topic(name: str) -> bool:
    return name.startswith(PREFIX)


def stamp(time_ns: int) -> Timestamp:
    return Timestamp(time_ns // 10**9, time_ns % 10**9)


def _yaw(heading: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(heading / 2), w=math.cos(heading / 2))


def colour(rgb, a: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


@dataclass(frozen=True)
class Mount:
    x: float
    y: float
    yaw: float
    z: float = SENSOR_Z_M  # above the floor
    pitch: float = 0.0     # below horizontal (the down IR looks ahead and down)


def mounts(robot_constants: dict | None = None) -> dict[str, Mount]:
    """Each range field's sensor mounting, from schemas/robot.json; a pitched one (the down IR) at
    its height above the floor standing (its z above the coxa joints, -legs.grounded_height up)."""
    constants = robot_constants or schemas.load("robot.json")
    sensors, standing = constants["sensors"], -constants["legs"]["grounded_height"]
    out = {f"ir_{name}": Mount(s["x"], s["y"], s["yaw"], standing + s["z"], s["pitch"]) if "pitch" in s
           else Mount(s["x"], s["y"], s["yaw"]) for name, s in sensors["ir"].items()}
    out["lidar"] = Mount(sensors["lidar"]["x"], sensors["lidar"]["y"], sensors["lidar"]["yaw"])
    return out


def transform(truth: dict, time_ns: int) -> FrameTransform:
    """sim/truth -> world -> base_link."""
    return FrameTransform(timestamp=stamp(time_ns), parent_frame_id=WORLD, child_frame_id=BASE_LINK,
                          translation=Vector3(x=float(truth["x"]), y=float(truth["y"]), z=0.0),
                          rotation=_yaw(float(truth["heading"])))


def ray(m: Mount, r: float) -> tuple[tuple, tuple]:
    """(start, end) in base_link of a range r measured by the sensor mounted at m."""
    start = (m.x, m.y, m.z)
    if m.pitch:
        level = float(r) * math.cos(m.pitch)
        end = (m.x + level * math.cos(m.yaw), m.y + level * math.sin(m.yaw), m.z - float(r) * math.sin(m.pitch))
    else:
        end = (m.x + float(r) * math.cos(m.yaw), m.y + float(r) * math.sin(m.yaw), m.z)
    return start, tuple(round(v, 4) for v in end)  # 0.1 mm: smaller zstd chunks, nothing lost to see


def ray_ends(ranges: dict, sensor_mounts: dict[str, Mount]) -> dict[str, tuple[tuple, tuple]]:
    """field -> (start, end) in base_link of each range measured (null or the LIDAR's no echo: no ray)."""
    out = {}
    for name in RANGES:
        r = measured(name, ranges.get(name))
        if r is not None:
            out[name] = ray(sensor_mounts[name], r)
    return out


def rays(ranges: dict, time_ns: int, sensor_mounts: dict[str, Mount]) -> SceneUpdate:
    """sensor/ranges -> one entity `rays` in base_link (frame-locked), a line per range measured."""
    lines = [LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=RAY_THICKNESS_M, scale_invariant=False,
                           points=[Point3(x=a[0], y=a[1], z=a[2]), Point3(x=b[0], y=b[1], z=b[2])],
                           color=colour(RAY_COLOURS[name]))
             for name, (a, b) in ray_ends(ranges, sensor_mounts).items()]
    return SceneUpdate(entities=[SceneEntity(timestamp=stamp(time_ns), frame_id=BASE_LINK, id="rays",
                                             frame_locked=True, lines=lines)])


def wall_cubes(segments) -> list[CubePrimitive]:
    out = []
    for x0, y0, x1, y1 in segments:
        length = math.hypot(x1 - x0, y1 - y0)
        out.append(CubePrimitive(
            pose=Pose(position=Vector3(x=(x0 + x1) / 2, y=(y0 + y1) / 2, z=WALL_HEIGHT_M / 2),
                      orientation=_yaw(math.atan2(y1 - y0, x1 - x0))),
            size=Vector3(x=length + WALL_THICKNESS_M, y=WALL_THICKNESS_M, z=WALL_HEIGHT_M),
            color=Color(r=0.75, g=0.75, b=0.78, a=1.0)))
    return out


def scene(time_ns: int, walls, footprint) -> SceneUpdate:
    """The robot (footprint polygon and a heading arrow, in base_link) and, if `walls` (segments
    x0, y0, x1, y1 in world) is not None, the maze as thin boxes in world."""
    t = stamp(time_ns)
    body = SceneEntity(
        timestamp=t, frame_id=BASE_LINK, id="robot", frame_locked=True,
        lines=[LinePrimitive(type=LinePrimitiveLineType.LineLoop, thickness=0.01, scale_invariant=False,
                             points=[Point3(x=float(x), y=float(y), z=0.02) for x, y in footprint],
                             color=Color(r=0.3, g=0.9, b=0.4, a=1.0))],
        arrows=[ArrowPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.02), orientation=_yaw(0.0)),
                               shaft_length=0.10, shaft_diameter=0.015, head_length=0.04, head_diameter=0.035,
                               color=Color(r=0.3, g=0.9, b=0.4, a=1.0))])
    entities = [body]
    if walls is not None:
        entities.insert(0, SceneEntity(timestamp=t, frame_id=WORLD, id="maze", frame_locked=False,
                                       cubes=wall_cubes(walls)))
    return SceneUpdate(entities=entities)


@dataclass
class Mapper:
    """Our messages, one at a time, to (topic, Foxglove message) pairs: the scene at the first
    message of a robot and every SCENE_EVERY_NS after, then what the message itself maps to.
    `walls`: the maze's wall segments in world, or None when the maze is not known."""

    walls: list | None = None
    robot_constants: dict | None = None
    _scene_at: dict = field(default_factory=dict)  # robot -> time of its last scene

    def __post_init__(self):
        constants = self.robot_constants or schemas.load("robot.json")
        self._mounts = mounts(constants)
        self._footprint = [tuple(p) for p in constants["body"]["footprint"]]

    def resend_scene(self) -> None:
        """The scene again with the next message of each robot (live: a client has just subscribed)."""
        self._scene_at.clear()

    def scene_due(self, robot: str, time_ns: int) -> bool:
        """Whether a message of `robot` at time_ns brings the scene (noted as sent if so)."""
        last = self._scene_at.get(robot)
        if last is None or time_ns - last >= SCENE_EVERY_NS:
            self._scene_at[robot] = time_ns
            return True
        return False

    def map(self, name: str | None, robot: str | None, message: dict | None, time_ns: int) -> list[tuple[str, object]]:
        """(topic, message) pairs; nothing for a message that is not mapped or is malformed."""
        if robot is None or message is None:
            return []
        out = []
        if self.scene_due(robot, time_ns):
            out.append((topic(robot, "scene"), scene(time_ns, self.walls, self._footprint)))
        try:
            if name == "sim_truth":
                out.append((topic(robot, "tf"), transform(message, time_ns)))
            elif name == "sensor_ranges":
                out.append((topic(robot, "rays"), rays(message, time_ns, self._mounts)))
        except (KeyError, TypeError, ValueError, OverflowError):
            pass  # a malformed message maps to nothing; its JSON channel keeps it as said
        return out
