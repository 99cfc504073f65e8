"""Refused payloads, counted by key and reason, with logging that a flood cannot turn into a
flood of log lines: one line per key and reason at most every `log_every_s` seconds, saying how
many were refused in between. Time is an input (ns), so the edge's pure core can use it too."""

from __future__ import annotations

from collections import Counter


class Refusals:
    def __init__(self, log_every_s: float = 5.0):
        self.counts: Counter = Counter()      # "cmd_walk.too_deep" -> n
        self._every_ns = int(log_every_s * 1e9)
        self._logged_at: dict[str, int] = {}
        self._logged_count: dict[str, int] = {}

    def refuse(self, name: str, reason: str, detail: str, now_ns: int) -> str | None:
        """Count one refusal of a `name` payload (a key-table name) for `reason`; returns the line
        to log, or None while this key and reason were logged less than log_every_s ago."""
        tag = f"{name}.{reason}"
        self.counts[tag] += 1
        last = self._logged_at.get(tag)
        if last is not None and now_ns - last < self._every_ns:
            return None
        since = self.counts[tag] - self._logged_count.get(tag, 0) - 1
        self._logged_at[tag] = now_ns
        self._logged_count[tag] = self.counts[tag]
        more = f" ({since} more refused since the last report)" if since else ""
        return f"refused a {name} payload ({reason}): {detail}{more}"

    def as_dict(self) -> dict[str, int]:
        return dict(sorted(self.counts.items()))
