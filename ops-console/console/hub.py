"""The ops console's event hub: zenoh callbacks only enqueue; one pump thread decodes every sample
(hexwire.payload against the key's schema), counts what it refuses and fans the rest out to the
open event streams of the page, rate-limiting the fast ones."""

from __future__ import annotations

import json
import logging
import math
import queue
import threading
import time

from hexwire import payload, schemas
from hexwire.ops.console.edgeclock import EdgeClock
from hexwire.ops.console.link import ROBOT_SIDE, LinkHealth
from hexwire.refusals import Refusals
from hexwire.roles import refusal, role_of_priority

log = logging.getLogger("hexwire.ops")

SUBSCRIBED = ("sensor_ranges", "sensor_ground", "sensor_corridor", "mode", "cmd_walk", "brain_decision",
              "brain_regulation", "edge_stats", "motor_status", "motor_debug", "sim_truth")
# Fast streams reach the page at most every RATE_LIMIT_S (the latest sample wins); the others
# (decisions, debug text, mode changes, stats) are events and all of them go through.
RATE_LIMITED = frozenset({"sensor_ranges", "sensor_ground", "sensor_corridor", "cmd_walk", "brain_regulation",
                          "motor_status", "sim_truth"})
RATE_LIMIT_S = 0.04
CLIENT_QUEUE = 1000
INBOX_MAX = 20_000             # samples waiting for the pump; beyond, new ones are dropped and counted
MAX_EVENT_STREAMS = 16         # open /api/events streams at once; more are answered 503
# Messages stamped with the robot's (the edge's) clock: the first one the console receives is the
# origin of the page's run time (with `hexwire run`, the start of the run)
ROBOT_CLOCK = frozenset({"sensor_ranges", "sensor_ground", "sensor_corridor", "mode", "edge_stats", "motor_status",
                         "motor_debug", "brain_decision", "brain_regulation"})
# what the console shows of the edge's inputs: a command the edge refuses by its sender's role
# (an observer's walk, an operator claiming the brain's source) is counted, never shown in force
EDGE_INPUTS = frozenset({"cmd_walk"})
UNEXPECTED = "unexpected"      # the refusal reason of a sample the pump failed on in a way it did not foresee
LINK_EVERY_S = 0.25            # the link's health goes to the page this often (it says "lost" within a second)
# stamped by the edge at the time it made them: the console's estimate of the edge's clock (edgeclock.py)
EDGE_STAMPED = frozenset({"sensor_ranges", "sensor_corridor", "mode"})


class EventHub:
    """Fans samples out to the event-stream clients. Every client gets a snapshot of the latest
    message of each kind when it joins, then the stream. Every sample is decoded against its
    key's schema; a refused one is counted by key and reason (`refusals`), logged at most every
    few seconds per key and reason, and goes no further. Nothing a sample holds can stop the pump:
    what fails unforeseen is counted too (reason "unexpected"), with its traceback in the log."""

    def __init__(self, rate_limit_s: float = RATE_LIMIT_S, max_streams: int = MAX_EVENT_STREAMS):
        self.inbox: queue.Queue = queue.Queue(INBOX_MAX)
        self.rate_limit_s = rate_limit_s
        self.max_streams = max_streams
        self.latest: dict[str, dict] = {}
        self.alive: dict[str, set[str]] = {}
        self.gone_at: dict[str, float] = {}   # role -> monotonic time its last token went
        self.origin_ns: int | None = None     # stamp_ns of the first robot-clock message received
        self.refusals = Refusals()
        self.handled = 0
        self._clients: set[queue.Queue] = set()
        self._lock = threading.Lock()   # latest, alive, refusals, clients: the pump writes, HTTP threads read
        self._pending: dict[str, dict] = {}
        self._sent_at: dict[str, float] = {}
        self.link = LinkHealth()
        self.edge_clock = EdgeClock()
        self._link_sent = -math.inf

    # zenoh threads: enqueue only
    def on_sample(self, name: str):
        robot_side = name in ROBOT_SIDE

        def callback(sample) -> None:
            received_ns = time.monotonic_ns()  # before any queue: the link's health, the edge's clock
            if robot_side:
                self.link.sample(received_ns / 1e9)
            size = len(sample.payload)
            if size > payload.MAX_BYTES:  # not even copied: the pump only counts it
                self._enqueue(name, ("too_large", name, size))
            else:
                # under the secure config the edge's router marks a command with its sender's role
                role = role_of_priority(sample.priority) if name in EDGE_INPUTS else None
                self._enqueue(name, ("msg", name, sample.payload.to_bytes(), role, received_ns))
        return callback

    def on_alive(self, sample) -> None:
        import zenoh  # noqa: PLC0415

        self._enqueue("alive", ("alive", str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def _enqueue(self, name: str, item: tuple) -> None:
        try:
            self.inbox.put_nowait(item)
        except queue.Full:  # a flood faster than the pump: the newest are dropped, and counted
            self.refuse(name, "inbox_full", f"{INBOX_MAX} samples already wait for the pump")

    def refuse(self, name: str, reason: str, detail: str, exc_info: bool = False) -> None:
        with self._lock:
            line = self.refusals.refuse(name, reason, detail, time.monotonic_ns())
        if line:
            log.warning("%s", line, exc_info=exc_info)

    # the pump thread
    def pump(self, stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                now = time.monotonic()
                waits = [self._sent_at[n] + self.rate_limit_s - now for n in self._pending]
                waits.append(self._link_sent + LINK_EVERY_S - now)
                try:
                    item = self.inbox.get(timeout=max(0.0, min(waits)))
                except queue.Empty:
                    item = None
                if item is not None:
                    self.handle(item)
                now = time.monotonic()
                self.flush(now)
                if now - self._link_sent >= LINK_EVERY_S:
                    self._link_sent = now
                    self.broadcast(self.link_event(now))
            except Exception as exc:  # noqa: BLE001 - handle() catches per sample; this keeps the pump up whatever else fails
                self.refuse("pump", UNEXPECTED, f"{type(exc).__name__}: {exc}", exc_info=True)
                self._pending.clear()

    def handle(self, item: tuple) -> None:
        """One inbox item; never raises (a failure is counted against the item's key)."""
        name = "alive" if item[0] == "alive" else item[1]
        try:
            self._handle(item)
            self.handled += 1
        except Exception as exc:  # noqa: BLE001 - one sample must never stop the pump
            self.refuse(name, UNEXPECTED, f"{type(exc).__name__}: {exc}", exc_info=True)

    def _handle(self, item: tuple) -> None:
        kind, name = item[0], item[1]
        if kind == "alive":
            parts = name.split("/")
            if len(parts) != 5:
                return self.refuse("alive", "not_a_token", f"{name[:120]}: not hex/<r>/alive/<role>/<id>")
            with self._lock:
                ids = self.alive.setdefault(parts[3], set())
                had = bool(ids)
                (ids.add if item[2] else ids.discard)(parts[4])
                if ids:
                    self.gone_at.pop(parts[3], None)
                elif had:
                    self.gone_at[parts[3]] = time.monotonic()
            return self.broadcast(self.alive_event())
        if kind == "new_run":
            return self._new_run()
        if kind == "too_large":
            return self.refuse(name, "too_large", f"{item[2]} bytes (at most {payload.MAX_BYTES})")
        try:
            msg = payload.decode(name, item[2])
        except schemas.MessageError as exc:
            return self.refuse(name, exc.code, str(exc))
        role = item[3] if len(item) > 3 else None
        why = refusal(name, role, msg.get("source")) if role is not None else None
        if why is not None:
            return self.refuse(name, why, f"put by the {role} with source {msg.get('source')!r}: the edge refuses it")
        if name in EDGE_STAMPED and len(item) > 4:
            self.edge_clock.observe(msg["stamp_ns"], item[4])
        with self._lock:
            self.latest[name] = msg
            first = self.origin_ns is None and name in ROBOT_CLOCK
            if first:
                self.origin_ns = msg["stamp_ns"]
        if first:
            self.broadcast({"type": "origin", "stamp_ns": msg["stamp_ns"]})
        if name in RATE_LIMITED:
            self._pending[name] = msg
            self._sent_at.setdefault(name, -math.inf)
        else:
            self.broadcast({"type": "msg", "name": name, "msg": msg})

    def flush(self, now: float) -> None:
        for name in [n for n in self._pending if now - self._sent_at[n] >= self.rate_limit_s]:
            self._sent_at[name] = now
            self.broadcast({"type": "msg", "name": name, "msg": self._pending.pop(name)})

    def alive_view(self) -> dict[str, list[str]]:
        with self._lock:
            return {role: sorted(ids) for role, ids in sorted(self.alive.items()) if ids}

    def gone_view(self) -> dict[str, float]:
        """role -> seconds since the last token of a role that had one went (roles alive again are not in it)."""
        now = time.monotonic()
        with self._lock:
            return {role: round(now - t, 3) for role, t in sorted(self.gone_at.items())}

    def alive_event(self) -> dict:
        return {"type": "alive", "alive": self.alive_view(), "gone": self.gone_view()}

    def link_event(self, now: float | None = None) -> dict:
        return {"type": "link", **self.link.view(time.monotonic() if now is None else now)}

    def new_run(self) -> None:
        """The robot's run starts again (hexwire run's new run): what the page shows of the last
        one goes (latest messages, the run time's origin, the link's counts), and the pages are told.
        The pump does it, in order with the samples (an HTTP thread only enqueues it)."""
        self.inbox.put(("new_run", "new_run"))

    def _new_run(self) -> None:
        with self._lock:
            self.latest.clear()
            self.origin_ns = None
        self._pending.clear()
        self.link.reset()
        self.edge_clock.reset()
        self.broadcast({"type": "new_run"})

    def snapshot(self) -> dict:
        """What /api/state shows of the hub, taken under the lock (the pump keeps writing)."""
        with self._lock:
            return {"clients": len(self._clients), "latest": dict(self.latest), "origin_ns": self.origin_ns,
                    "refused": self.refusals.as_dict(), "handled": self.handled}

    def broadcast(self, event: dict) -> None:
        text = _event_text(event)
        with self._lock:
            clients = list(self._clients)
        for q in clients:
            try:
                q.put_nowait(text)
            except queue.Full:  # a stalled page: it loses its oldest events, never the newest
                try:
                    q.get_nowait()
                except queue.Empty:
                    pass
                q.put_nowait(text)

    def join(self) -> queue.Queue | None:
        """A new client's queue, primed with the snapshot; None when MAX_EVENT_STREAMS are open."""
        q: queue.Queue = queue.Queue(CLIENT_QUEUE)
        q.put_nowait(_event_text(self.alive_event()))
        q.put_nowait(_event_text(self.link_event()))
        with self._lock:
            if len(self._clients) >= self.max_streams:
                return None
            if self.origin_ns is not None:
                q.put_nowait(_event_text({"type": "origin", "stamp_ns": self.origin_ns}))
            for name, msg in sorted(self.latest.items()):
                q.put_nowait(_event_text({"type": "msg", "name": name, "msg": msg}))
            self._clients.add(q)
        return q

    def leave(self, q: queue.Queue) -> int:
        """Returns how many clients are left."""
        with self._lock:
            self._clients.discard(q)
            return len(self._clients)

    @property
    def client_count(self) -> int:
        with self._lock:
            return len(self._clients)


def _event_text(event: dict) -> str:
    """One event as a single line of ASCII JSON (newlines and every non-ASCII character escaped,
    so it fits an SSE `data:` line)."""
    return json.dumps(event, separators=(",", ":"), allow_nan=False)
