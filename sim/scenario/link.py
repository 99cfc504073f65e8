"""A WiFi link between the robot side (the edge) and a laptop brain, on the simulated clock: each
message waits latency +- jitter (uniform, seeded), and each direction keeps its order, as one TCP
stream does (toxiproxy's latency toxic in the link rig delays a stream the same way). Pure: the
harness hands it the time; the same seed gives the same run."""

from __future__ import annotations

import math
import random
from collections import deque

DIRECTIONS = ("to_brain", "to_edge")


class LinkError(ValueError):
    pass


class Link:
    def __init__(self, latency_ms: float, jitter_ms: float = 0.0, seed: int = 0):
        for name, v in (("latency", latency_ms), ("jitter", jitter_ms)):
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0 <= v <= 60_000):
                raise LinkError(f"link {name} {v!r} ms: must be a number of milliseconds in 0..60000")
        if jitter_ms > latency_ms:
            raise LinkError(f"link jitter {jitter_ms:g} ms is more than its latency {latency_ms:g} ms: "
                            "a message cannot arrive before it was sent")
        self.latency_ms, self.jitter_ms = float(latency_ms), float(jitter_ms)
        self._rng = random.Random(seed)
        self._queue = {d: deque() for d in DIRECTIONS}
        self._last = dict.fromkeys(DIRECTIONS, 0)
        self.sent = dict.fromkeys(DIRECTIONS, 0)

    def send(self, direction: str, now_ns: int, item) -> None:
        delay_ms = self.latency_ms + self._rng.uniform(-self.jitter_ms, self.jitter_ms)
        at = max(self._last[direction], now_ns + int(delay_ms * 1e6))
        self._last[direction] = at
        self._queue[direction].append((at, item))
        self.sent[direction] += 1

    def due(self, direction: str, now_ns: int) -> list:
        q, out = self._queue[direction], []
        while q and q[0][0] <= now_ns:
            out.append(q.popleft()[1])
        return out

    def next_ns(self) -> int | None:
        """when the next message arrives on either side (None: nothing on the way)"""
        times = [q[0][0] for q in self._queue.values() if q]
        return min(times) if times else None
