"""The two Foxglove messages a recording has most of, as protobuf bytes, without building the SDK's
objects: the bytes of `foxglove.transform(truth, t).encode()` and `foxglove.rays(ranges, t,
mounts).encode()` (tests/test_foxglove.py checks them equal on generated messages). Pure.

Why: building a SceneUpdate of rays with the SDK's classes (twenty-odd objects) took 70-100 us a
sensor/ranges message here, most of the recorder's time per message (record/README.md). Here the
parts that never change are encoded once by the SDK itself, and each ray (a field and its
range) once: the ranges come in centimetres, so a run has a few hundred of them per sensor.

Protobuf as the SDK (prost) writes it: fields in number order, a double or integer field left
out when it is zero (so -0.0 too), an embedded message always written when set."""

from __future__ import annotations

import math
import struct

from foxglove.messages import (
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    SceneEntity,
    SceneUpdate,
)

from hexwire.record import foxglove

_DOUBLE = struct.Struct("<d")
_LINE_CACHE_MAX = 1024  # rays kept per sensor (a run has a few hundred); past it the cache starts again
_BYTES = [bytes((i,)) for i in range(0x80)]


def _varint(n: int) -> bytes:
    """A non-negative integer as a protobuf varint; up to 35 bits (a Timestamp's nanos) without a loop."""
    if n < 0x80:
        return _BYTES[n]
    if n < 0x4000:
        return bytes((n & 0x7F | 0x80, n >> 7))
    if n < 0x200000:
        return bytes((n & 0x7F | 0x80, n >> 7 & 0x7F | 0x80, n >> 14))
    if n < 0x10000000:
        return bytes((n & 0x7F | 0x80, n >> 7 & 0x7F | 0x80, n >> 14 & 0x7F | 0x80, n >> 21))
    if n < 0x800000000:
        return bytes((n & 0x7F | 0x80, n >> 7 & 0x7F | 0x80, n >> 14 & 0x7F | 0x80, n >> 21 & 0x7F | 0x80, n >> 28))
    out = bytearray()
    while n > 0x7F:
        out.append(n & 0x7F | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _embedded(tag: int, body: bytes) -> bytes:
    return bytes((tag,)) + _varint(len(body)) + body


def _doubles(*values: float) -> bytes:
    """Fields 1, 2, ... of doubles (Point3, Vector3, Quaternion), zeros left out."""
    return b"".join(bytes((i << 3 | 1,)) + _DOUBLE.pack(v) for i, v in enumerate(values, 1) if v != 0.0)


def timestamp(time_ns: int) -> bytes:
    """A Timestamp message's body (seconds: 1, nanos: 2, varints); the SDK's seconds are 32-bit."""
    seconds, nanos = divmod(time_ns, 10**9)
    if not 0 <= seconds < 2**32:
        raise OverflowError(f"time {time_ns} ns: seconds outside the Timestamp's 32 bits")
    return (b"\x08" + _varint(seconds) if seconds else b"") + (b"\x10" + _varint(nanos) if nanos else b"")


# FrameTransform: timestamp 1, parent_frame_id 2, child_frame_id 3, translation 4, rotation 5
_TF_FRAMES = FrameTransform(parent_frame_id=foxglove.WORLD, child_frame_id=foxglove.BASE_LINK).encode()


def transform(truth: dict, time_ns: int) -> bytes:
    """foxglove.transform(truth, time_ns).encode(); the same errors for a malformed truth."""
    x, y, heading = float(truth["x"]), float(truth["y"]), float(truth["heading"])
    z, w = math.sin(heading / 2), math.cos(heading / 2)
    return (_embedded(0x0A, timestamp(time_ns)) + _TF_FRAMES + _embedded(0x22, _doubles(x, y, 0.0))
            + _embedded(0x2A, _doubles(0.0, 0.0, z, w)))


class Rays:
    """foxglove.rays(ranges, time_ns, mounts).encode(), each ray's bytes made once."""

    def __init__(self, sensor_mounts: dict[str, foxglove.Mount]):
        self._mounts = sensor_mounts
        # per range field: its value (a float) -> its ray, in the order of foxglove.RANGES
        self._caches: list[tuple[str, dict[float, bytes]]] = [(name, {}) for name in foxglove.RANGES]
        self._seconds, self._seconds_field = None, b""  # the Timestamp's seconds, encoded, of the last message
        # what of a line does not depend on the range: type, thickness, scale_invariant, the start
        # point (fields 1-5), then after the end point (5) the colour (6); encoded by the SDK
        self._head, self._tail = {}, {}
        for name in foxglove.RANGES:
            m = sensor_mounts[name]
            self._head[name] = LinePrimitive(
                type=LinePrimitiveLineType.LineStrip, thickness=foxglove.RAY_THICKNESS_M, scale_invariant=False,
                points=[Point3(x=m.x, y=m.y, z=m.z)]).encode()
            self._tail[name] = LinePrimitive(color=foxglove.colour(foxglove.RAY_COLOURS[name])).encode()
        # SceneEntity: timestamp 1, frame_id 2, id 3, frame_locked 5, lines 11
        self._entity = SceneEntity(frame_id=foxglove.BASE_LINK, id="rays", frame_locked=True).encode()

    def _line(self, name: str, value) -> bytes:
        """The ray of a range field's value as an embedded line (field 11), b"" for no ray."""
        r = foxglove.measured(name, value)
        if r is None:
            return b""
        _, end = foxglove.ray(self._mounts[name], r)
        return _embedded(0x5A, self._head[name] + _embedded(0x2A, _doubles(*end)) + self._tail[name])

    def _keep(self, name: str, cache: dict, value: float) -> bytes:
        if len(cache) >= _LINE_CACHE_MAX:
            cache.clear()
        line = cache[value] = self._line(name, value)
        return line

    def encode(self, ranges: dict, time_ns: int) -> bytes:
        get, lines = ranges.get, []
        for name, cache in self._caches:
            value = get(name)
            if type(value) is float:  # its own key: 1 == 1.0 == True, other types would meet in the cache
                line = cache.get(value)
                if line is None:
                    line = self._keep(name, cache, value)
            else:
                line = self._line(name, value)
            lines.append(line)
        seconds, nanos = divmod(time_ns, 1_000_000_000)
        if seconds != self._seconds:
            self._seconds_field = timestamp(seconds * 1_000_000_000)  # raises as timestamp() does
            self._seconds = seconds
        stamp = self._seconds_field + (b"\x10" + _varint(nanos) if nanos else b"")
        entity = b"".join((b"\x0a", _BYTES[len(stamp)], stamp, self._entity, *lines))  # a Timestamp is < 128 bytes
        return b"\x12" + _varint(len(entity)) + entity  # SceneUpdate: entities 2


class Mapper(foxglove.Mapper):
    """foxglove.Mapper's messages as (topic, SDK message class, bytes): the bytes of each message's
    encode(), the class for its schema (`.get_schema()`)."""

    def __post_init__(self):
        super().__post_init__()
        self._rays = Rays(self._mounts)

    def encoded(self, name: str | None, robot: str | None, message: dict | None, time_ns: int) -> list[tuple[str, type, bytes]]:
        if message is None:
            return []
        encode = self.encoder(name, robot)
        return encode(message, time_ns) if encode is not None else []

    def encoder(self, name: str | None, robot: str | None):
        """The mapping of a key's messages (name and robot from the key table), made once per key:
        a function (message, log time) -> [(topic, class, bytes)], or None (no robot: nothing)."""
        if robot is None:
            return None
        scene_topic, tf_topic, rays_topic = (foxglove.topic(robot, what) for what in ("scene", "tf", "rays"))
        scene_at, rays = self._scene_at, self._rays.encode

        def scene_if_due(time_ns: int) -> list:
            last = scene_at.get(robot)
            if last is not None and time_ns - last < foxglove.SCENE_EVERY_NS:
                return []
            scene_at[robot] = time_ns  # as scene_due()
            return [(scene_topic, SceneUpdate, foxglove.scene(time_ns, self.walls, self._footprint).encode())]

        def ranges(message: dict, time_ns: int) -> list:
            out = scene_if_due(time_ns)
            try:
                out.append((rays_topic, SceneUpdate, rays(message, time_ns)))
            except (KeyError, TypeError, ValueError, OverflowError):
                pass  # a malformed message maps to nothing, as foxglove.Mapper.map
            return out

        def truth(message: dict, time_ns: int) -> list:
            out = scene_if_due(time_ns)
            try:
                out.append((tf_topic, FrameTransform, transform(message, time_ns)))
            except (KeyError, TypeError, ValueError, OverflowError):
                pass
            return out

        return ranges if name == "sensor_ranges" else truth if name == "sim_truth" else lambda message, t: scene_if_due(t)
