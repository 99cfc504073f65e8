"""Gap marks: where a recording may be missing messages, written into the file itself on a channel
of its own, `hex/<r>/record/gap` (schemas/zenoh/record_gap.schema.json), so that whoever reads the
file sees it.

Two causes, both seen by the recorder:
- "link lost": zenoh closed the session's transport to its router (a client's one router: the
  edge's, or any router a --zenoh-config names) and later opened it again. The mark runs from the
  last message received before the loss (the loss itself if none had come) to the first message
  after the return: until the router has the recorder's subscription again, a few ms after the
  transport, messages still go astray. If none comes within the silence bound, the mark ends at
  the return and a silence mark follows.
- "silence": nothing received for longer than a bound (--gap-s, default GAP_S) while the link held:
  a stall shorter than zenoh's lease, or every publisher gone quiet. From the last message before
  it to the first after. None before the first message of all.

A mark's log time is its start, its stamp_ns the moment it was made (its end). `Gaps` is the pure
core (times in, gaps out); `LinkWatch` takes the transport events from zenoh's thread; `GapMarks`
writes the marks through the recorder, in the order of the receive times, so a mark sits between
the messages it separates."""

from __future__ import annotations

import collections
import time
from typing import NamedTuple

import zenoh

from hexwire import schemas

# A live edge publishes sensor/ranges at 25 Hz and edge/stats every second, so hex/<r>/** is never
# quiet for two seconds unless something is wrong; the link rig's 3 s stall (shorter than zenoh's
# 5 s lease: the transport stays) is past it.
GAP_S = 2.0
LINK_LOST, SILENCE = "link lost", "silence"
NO_GAPS: list = []  # never appended to


class Gap(NamedTuple):
    start_ns: int
    end_ns: int
    reason: str


class Gaps:
    """Feed it, in the order of their times, each message's receive time and the link's events."""

    def __init__(self, silence_ns: int | None):
        self.silence_ns = silence_ns or None   # None or 0: no silence marks
        self.last_ns: int | None = None        # receive time of the last message
        self.lost_from: int | None = None      # the link went: the start of its gap
        self.back_at: int | None = None        # and came back: the gap runs on to the first message after

    def _link_gap(self, end_ns: int) -> Gap:
        gap = Gap(self.lost_from, end_ns, LINK_LOST)
        self.lost_from = self.back_at = None
        return gap

    def message(self, t_ns: int) -> list[Gap]:
        """A message received at t_ns is about to be written: the gaps it ends. The link's gap ends
        at the first message after the return (messages may be lost until the router has the
        subscription again), unless that comes past the silence bound: then the link's gap ends at
        the return and a silence follows."""
        last = self.last_ns
        if self.lost_from is None and (last is None or self.silence_ns is None or t_ns - last <= self.silence_ns):
            self.last_ns = t_ns  # the case of nearly every message, on the recorder's hot path: no gap
            return NO_GAPS
        out = []
        if self.lost_from is not None:
            back = self.back_at
            if back is None or self.silence_ns is None or t_ns - back <= self.silence_ns:
                self.last_ns = t_ns
                return [self._link_gap(t_ns)]
            out.append(self._link_gap(back))
            self.last_ns = back
        if self.silence_ns and self.last_ns is not None and t_ns - self.last_ns > self.silence_ns:
            out.append(Gap(self.last_ns, t_ns, SILENCE))
        self.last_ns = t_ns
        return out

    def link_lost(self, t_ns: int) -> None:
        if self.lost_from is None:
            self.lost_from = self.last_ns if self.last_ns is not None else t_ns
        self.back_at = None  # lost again before anything came: the same gap

    def link_back(self, t_ns: int) -> None:
        if self.lost_from is not None and self.back_at is None:
            self.back_at = t_ns  # a transport opened with none lost (the first one) is nothing

    def tick(self, now_ns: int) -> list[Gap]:
        """No message: the link's gap, once it has been back longer than the silence bound with
        nothing; what follows is a silence, from the return."""
        if self.back_at is None or self.silence_ns is None or now_ns - self.back_at <= self.silence_ns:
            return []
        back = self.back_at
        self.last_ns = back
        return [self._link_gap(back)]

    def close(self, now_ns: int) -> list[Gap]:
        """The recording ends: the link's gap, if it is open, to the end."""
        return [self._link_gap(now_ns)] if self.lost_from is not None else []


def mark(gap: Gap, seq: int) -> bytes:
    """The record_gap message of a gap."""
    return schemas.canonical_json({"stamp_ns": gap.end_ns, "seq": seq, "start_ns": gap.start_ns,
                                   "end_ns": gap.end_ns, "reason": gap.reason})


class LinkWatch:
    """The session's transports to routers going ("lost") and coming ("back"), with the time, from
    zenoh's thread; taken by the writer loop."""

    def __init__(self, session, clock=time.time_ns):
        self.events: collections.deque = collections.deque()  # (kind, time_ns), appended by zenoh's thread
        self._clock = clock
        self._listener = session.info.declare_transport_events_listener(self._on)

    def _on(self, event) -> None:
        if event.transport.whatami == zenoh.WhatAmI.ROUTER:
            self.events.append(("lost" if event.kind == zenoh.SampleKind.DELETE else "back", self._clock()))

    def until(self, t_ns: int) -> list[tuple[str, int]]:
        """The events up to t_ns, oldest first, taken."""
        out = []
        while self.events and self.events[0][1] <= t_ns:
            out.append(self.events.popleft())
        return out

    def close(self) -> None:
        self._listener.undeclare()


class GapMarks:
    """Writes the marks through `write(key, payload, log_time_ns)` (Recorder.write) and says each."""

    def __init__(self, robot: str, silence_s: float, watch: LinkWatch | None, write, say):
        self.key = schemas.key("record_gap", robot)
        self.gaps = Gaps(int(silence_s * 1e9))
        self._watch, self._write, self._say = watch, write, say
        self.count = 0

    def _put(self, gaps: list[Gap]) -> None:
        for gap in gaps:
            self._write(self.key, mark(gap, self.count), gap.start_ns)
            self.count += 1
            start = time.strftime("%H:%M:%S", time.gmtime(gap.start_ns / 1e9))
            self._say(f"marked a gap in the recording ({gap.reason}): {(gap.end_ns - gap.start_ns) / 1e9:.1f} s from "
                      f"{start}Z, on {self.key}")

    def _events(self, t_ns: int) -> None:
        if self._watch is None or not self._watch.events:
            return
        for kind, at in self._watch.until(t_ns):
            if kind == "lost":
                self.gaps.link_lost(at)
            else:
                self.gaps.link_back(at)

    def before(self, t_ns: int) -> None:
        """A message received at t_ns is next: the marks due before it."""
        if self._watch is not None and self._watch.events:
            self._events(t_ns)
        gaps = self.gaps.message(t_ns)
        if gaps:
            self._put(gaps)

    def idle(self, now_ns: int) -> None:
        """No message: the link's events so far, and its gap if it is due."""
        self._events(now_ns)
        self._put(self.gaps.tick(now_ns))

    def close(self, now_ns: int) -> None:
        self._events(now_ns)
        self._put(self.gaps.close(now_ns))
        if self._watch:
            self._watch.close()
