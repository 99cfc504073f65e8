"""The edge's clock as the console estimates it, so that a walk it puts carries a time the edge can
judge (DESIGN.md "Fresh or nothing": the edge refuses a walk older than edge.walk_max_age_ms and
slows one older than two sensor periods).

The console runs on a laptop whose monotonic clock has nothing to do with the Pi's. Every
sensor/ranges, sensor/corridor and mode sample carries the edge's clock at the time it was made; received here at
local time t, it says edge_clock - local_clock >= stamp - t (the sample took some time to come).
The largest of these over the last WINDOW_S is the offset less the quickest sample's one-way
delay: a walk stamped with it looks to the edge about one way's delay older than it is, never
younger (a stamp ahead of the edge's clock would be refused as from the future). A Pi rebooted
(its clock begins again) shows as offsets far below the kept one: the window starts over.

Pure: the times come in as arguments; a lock, because the pump observes while HTTP threads stamp."""

from __future__ import annotations

import collections
import threading

WINDOW_S = 10.0
JUMP_S = 2.0     # an offset this far below the best kept is a new clock (the Pi rebooted), not a slow sample


class EdgeClock:
    def __init__(self, window_s: float = WINDOW_S):
        self.window_ns = int(window_s * 1e9)
        self._lock = threading.Lock()
        self._kept: collections.deque[tuple[int, int]] = collections.deque()  # (local_ns, offset_ns), offsets decreasing

    def observe(self, edge_stamp_ns: int, local_ns: int) -> None:
        """A sample stamped by the edge at edge_stamp_ns, received at local_ns."""
        offset = edge_stamp_ns - local_ns
        with self._lock:
            if self._kept and offset < self._kept[0][1] - JUMP_S * 1e9:
                self._kept.clear()
            while self._kept and self._kept[-1][1] <= offset:  # a sliding maximum: only offsets that may be it later
                self._kept.pop()
            self._kept.append((local_ns, offset))
            self._expire(local_ns)

    def _expire(self, local_ns: int) -> None:
        while self._kept and local_ns - self._kept[0][0] > self.window_ns:
            self._kept.popleft()

    def now(self, local_ns: int) -> int | None:
        """The edge's clock now, as estimated; None when no edge sample came within the window."""
        with self._lock:
            self._expire(local_ns)
            return local_ns + self._kept[0][1] if self._kept else None

    def reset(self) -> None:
        with self._lock:
            self._kept.clear()
