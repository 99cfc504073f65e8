"""The health of the link between the console and the robot, as the console server sees it: the age
of the newest sample from the robot side, whether the link is lost, how often it came back, since
when it is back, and the round-trip time of a zenoh query.

The link is lost when no sample from the robot side (the edge's keys: sensor/ranges at 25 Hz, mode
and edge/stats at 1 Hz, ...) came for LOST_AFTER_S: the edge's deadman (robot.json edge.deadman_ms,
500 ms, twelve sensor periods). A driven robot has stopped itself by then, so the page says "lost"
when the robot no longer obeys it; a shorter bound (two sensor periods, 80 ms) would flap on a WiFi
link whose jitter alone is 25 to 100 ms each way. The first sample after a loss is a reconnect.

LinkHealth is a pure state with the clock passed in; the hub calls sample() from zenoh's threads
(a float and a counter under a lock), the prober's thread calls rtt(), the pump calls view()."""

from __future__ import annotations

import threading

from hexwire import schemas

LOST_AFTER_S = schemas.robot()["edge"]["deadman_ms"] / 1000
# what the edge publishes: a sample of any of these says the robot side is reachable
ROBOT_SIDE = frozenset({"sensor_ranges", "sensor_ground", "sensor_corridor", "mode", "edge_stats", "motor_status",
                        "motor_debug"})
RTT_STALE_S = 3.0      # a round trip measured longer ago than this is no longer shown as the link's


class LinkHealth:
    def __init__(self, lost_after_s: float = LOST_AFTER_S):
        self.lost_after_s = lost_after_s
        self._lock = threading.Lock()
        self.newest: float | None = None     # receive time (monotonic) of the newest robot-side sample
        self.reconnects = 0
        self.back_at: float | None = None    # when the link last came back after a loss
        self.lost_at: float | None = None    # when it was last seen lost (None: not lost now)
        self.rtt_s: float | None = None
        self.rtt_at: float | None = None
        self.rtt_to = ""
        self.rtt_error = ""

    def sample(self, now: float) -> None:
        with self._lock:
            if self.newest is not None and (self.lost_at is not None or now - self.newest > self.lost_after_s):
                self.reconnects += 1
                self.back_at = now
            self.lost_at = None
            self.newest = now

    def rtt(self, now: float, rtt_s: float | None, to: str, error: str = "") -> None:
        """A round trip measured now (None: no answer; error says why)."""
        with self._lock:
            self.rtt_to, self.rtt_error = to, error
            if rtt_s is not None:
                self.rtt_s, self.rtt_at = rtt_s, now

    def reset(self) -> None:
        """A new run: nothing seen of it yet."""
        with self._lock:
            self.newest = self.back_at = self.lost_at = None
            self.reconnects = 0

    def view(self, now: float) -> dict:
        """What the page shows: ages and times in seconds, the round trip in ms."""
        with self._lock:
            age = None if self.newest is None else now - self.newest
            lost = age is None or age > self.lost_after_s
            if lost and self.newest is not None and self.lost_at is None:
                self.lost_at = self.newest + self.lost_after_s
            fresh_rtt = self.rtt_at is not None and now - self.rtt_at <= RTT_STALE_S
            return {"newest_age_s": None if age is None else round(age, 3),
                    "lost": lost, "ever": self.newest is not None, "lost_after_s": self.lost_after_s,
                    "reconnects": self.reconnects,
                    "since_back_s": None if self.back_at is None or lost else round(now - self.back_at, 1),
                    "rtt_ms": round(self.rtt_s * 1000, 1) if fresh_rtt else None, "rtt_to": self.rtt_to,
                    "rtt_error": "" if fresh_rtt else self.rtt_error}
