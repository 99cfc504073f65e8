"""Writing `hexwire view`'s items into a rerun recording stream.

Two timelines: "time", the recording's own clock (log time since its first message; in live mode
receive time since the view started), and "stamp", each message's source time (`stamp_ns`, the
simulated clock in the simulator). The top view (maze walls, true pose and path) is in a 3D space
"world" with z up, seen from above: rerun's 2D views always draw y downwards, which would mirror
the maze (its y points north)."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import rerun as rr

from hexwire.ops.view.entities import PATH, POSE, WALLS, Item

APPLICATION_ID = "hexwire"
HEADING_ARROW_M = 0.12  # drawn length of the heading arrow, about the body's half length


def new_stream(recording_id: str) -> rr.RecordingStream:
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id, send_properties=False)
    return stream


def log_world(stream: rr.RecordingStream, segments: list[tuple[float, float, float, float]] | None) -> None:
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if segments:
        strips = [[[x0, y0, 0.0], [x1, y1, 0.0]] for x0, y0, x1, y1 in segments]
        stream.log(WALLS, rr.LineStrips3D(strips, colors=[200, 200, 200]), static=True)


def log_path(stream: rr.RecordingStream, poses: list[tuple[float, float, float]]) -> None:
    """The whole true path as one static strip (the pose over time is on POSE)."""
    if len(poses) >= 2:
        stream.log(PATH, rr.LineStrips3D([[[x, y, 0.0] for x, y, _ in poses]], colors=[80, 160, 255]), static=True)


def _arrow(pose: tuple[float, float, float]) -> tuple[list[float], list[float]]:
    x, y, heading = pose
    return [x, y, 0.0], [HEADING_ARROW_M * math.cos(heading), HEADING_ARROW_M * math.sin(heading), 0.0]


class Columns:
    """Items gathered per entity and sent as columns at the end: a recording of tens of thousands
    of messages converts in well under a second, where one rr.log per value would not."""

    def __init__(self) -> None:
        self._rows: dict[tuple[str, str], list[tuple[int, int, object]]] = defaultdict(list)

    def add(self, time_ns: int, stamp_ns: int | None, item: Item) -> None:
        self._rows[(item.path, item.kind)].append((time_ns, -1 if stamp_ns is None else stamp_ns, item.value))

    def poses(self) -> list[tuple[float, float, float]]:
        return [v for _, _, v in self._rows.get((POSE, "pose"), [])]

    def send(self, stream: rr.RecordingStream) -> dict[str, int]:
        """Send every column; returns the row count per entity path."""
        counts = {}
        for (path, kind), rows in sorted(self._rows.items()):
            times = np.array([r[0] for r in rows], dtype=np.int64).astype("timedelta64[ns]")
            indexes = [rr.TimeColumn("time", duration=times)]
            stamps = [r[1] for r in rows]
            if all(s >= 0 for s in stamps):
                indexes.append(rr.TimeColumn("stamp", duration=np.array(stamps, dtype=np.int64).astype("timedelta64[ns]")))
            values = [r[2] for r in rows]
            if kind == "scalar":
                columns = rr.Scalars.columns(scalars=np.array(values, dtype=np.float64))
            elif kind == "text":
                columns = rr.TextLog.columns(level=[v[0] for v in values], text=[v[1] for v in values])
            else:
                arrows = [_arrow(v) for v in values]
                columns = [*rr.Points3D.columns(positions=np.array([a[0] for a in arrows], dtype=np.float32)),
                           *rr.Arrows3D.columns(origins=np.array([a[0] for a in arrows], dtype=np.float32),
                                                vectors=np.array([a[1] for a in arrows], dtype=np.float32))]
            stream.send_columns(path, indexes=indexes, columns=columns)
            counts[path] = len(rows)
        return counts


def log_item(stream: rr.RecordingStream, time_ns: int, stamp_ns: int | None, item: Item) -> None:
    """One item as it arrives (live mode)."""
    stream.set_time("time", duration=np.timedelta64(time_ns, "ns"))
    if stamp_ns is not None:
        stream.set_time("stamp", duration=np.timedelta64(stamp_ns, "ns"))
    if item.kind == "scalar":
        stream.log(item.path, rr.Scalars(item.value))
    elif item.kind == "text":
        level, text = item.value
        stream.log(item.path, rr.TextLog(text, level=level))
    else:
        origin, vector = _arrow(item.value)
        stream.log(item.path, rr.Points3D([origin]), rr.Arrows3D(origins=[origin], vectors=[vector]))
