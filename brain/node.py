"""The thin zenoh shell around the pure core: subscriptions and queries feed a queue (zenoh's
callbacks run on its own threads and only enqueue); one loop thread steps the core and publishes
what it returns. Same node on the Pi and on a laptop: only the zenoh session's endpoints differ.

Every payload goes through hexwire.payload before the core sees it; a refused one is counted by
key and reason (published once a second on brain/stats), logged at most every few seconds, and
never reaches the core. A parameter query that is refused is answered with the reason."""

from __future__ import annotations

import faulthandler
import logging
import queue
import sys
import time

import zenoh

from hexwire import payload, schemas
from hexwire.refusals import Refusals
from hexwire.stopflag import StopFlag

from . import core, mapfile

log = logging.getLogger("hexwire.brain")
SUBSCRIBED = ("sensor_ranges", "motor_status", "mode")
PUBLISHED = ("cmd_walk", "cmd_servo_speed", "cmd_obstacle_gait", "brain_decision", "brain_regulation", "brain_stats")
STATS_EVERY_S = 1.0
INBOX_LIMIT = 10_000  # inputs waiting for the loop; beyond it a flood is dropped and counted
# the loop comes round at least every 0.2 s; if it has not for this long, every thread's stack goes
# to stderr (again each period), so a brain that stands with its token up says where it is stuck
STUCK_S = 20.0
NEWEST_ONLY = frozenset({"sensor_ranges"})  # of these, a waiting input is passed over for a newer one


def newest_only(batch: list) -> tuple[list, dict[str, int]]:
    """The inputs of `batch` (in arrival order) the brain should act on: every one, except an
    input of NEWEST_ONLY that a newer one of its key follows; and how many were passed over, by
    key. After a stall the link delivers seconds of sensor frames at once: a walk computed from
    any but the newest would be an old decision (DESIGN.md, fresh or nothing)."""
    last = {}
    for i, item in enumerate(batch):
        if isinstance(item, tuple) and item[0] in NEWEST_ONLY:
            last[item[0]] = i
    kept, skipped = [], {}
    for i, item in enumerate(batch):
        if isinstance(item, tuple) and item[0] in NEWEST_ONLY and last[item[0]] != i:
            skipped[item[0]] = skipped.get(item[0], 0) + 1
        else:
            kept.append(item)
    return kept, skipped


def _arm_stack_dump() -> None:
    """faulthandler writes to a file descriptor: stderr's, or the process's own when stderr has
    none (a test's captured stream); without either, no dump."""
    for stream in (sys.stderr, sys.__stderr__):
        try:
            faulthandler.dump_traceback_later(STUCK_S, repeat=True, file=stream)
            return
        except (AttributeError, ValueError, OSError, RuntimeError):
            continue


class BrainNode:
    def __init__(self, state: core.BrainState, session: zenoh.Session, robot: str = "hex1", node_id: str | None = None,
                 save_map=None):
        """`session`: an open zenoh session (hexwire.zsession.open_session); the node closes it.
        `save_map`: a path the brain's map is written to (atomically) when the robot has left the
        maze and when the node closes."""
        self.state = state
        self.save_map = save_map
        self.robot = robot
        self.keys = {n: schemas.key(n, robot) for n in SUBSCRIBED + PUBLISHED + ("params_brain",)}
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.session = session
        self.node_id = node_id or str(self.session.zid())
        alive = schemas.key("alive", robot, role="brain", id=self.node_id)
        self._declared = [self.session.declare_subscriber(self.keys[n], self._enqueue(n)) for n in SUBSCRIBED]
        self._declared.append(self.session.declare_subscriber(self.keys["params_brain"], self._enqueue("params_brain")))
        self._declared.append(self.session.declare_queryable(self.keys["params_brain"], self.inbox.put))
        self._publishers = {n: self.session.declare_publisher(self.keys[n], encoding=zenoh.Encoding.APPLICATION_JSON)
                            for n in PUBLISHED}
        self._token = self.session.liveliness().declare_token(alive)
        self._stop = StopFlag()  # stop() runs in a signal handler
        self.refusals = Refusals()
        self.inputs: dict[str, int] = {}
        self.skipped: dict[str, int] = {}
        self._stats_seq = 0
        self._stats_at = time.monotonic()

    def _enqueue(self, name: str):
        def callback(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            if self.inbox.qsize() >= INBOX_LIMIT:
                self._refuse(name, "flood", f"more than {INBOX_LIMIT} inputs waiting")
                return
            self.inbox.put((name, sample.payload.to_bytes()))
        return callback

    def _params_json(self) -> bytes:
        return schemas.canonical_json(self.state.params)

    def _handle_query(self, query: zenoh.Query) -> None:
        if query.payload is None:
            query.reply(self.keys["params_brain"], self._params_json(), encoding=zenoh.Encoding.APPLICATION_JSON)
            return
        try:
            change = payload.parse(query.payload.to_bytes())
        except payload.PayloadError as exc:
            self._refuse("params_brain", exc.reason, str(exc))
            query.reply_err(f"params_brain: field '(payload)': {exc}")
            return
        outs = self._step([("params_brain", change)])
        refused = [m["reason"] for n, m in outs if n == "params_refused"]
        if refused:
            query.reply_err(refused[0])
        else:
            query.reply(self.keys["params_brain"], self._params_json(), encoding=zenoh.Encoding.APPLICATION_JSON)

    def _step(self, inputs) -> list:
        self.state, outs = core.step(self.state, inputs)
        # serialised before the first put, so zenoh sends a step's outputs in one batch a peer
        for pub, data in [(self._publishers[n], schemas.canonical_json(m)) for n, m in outs if n in self._publishers]:
            pub.put(data)
        for name, msg in outs:
            if name == "brain_decision" and msg["decision"] == "exited":
                self.write_map()
            elif name == "params_refused":
                self._refuse("params_brain", "schema", msg["reason"])
            elif name == "params_in_force":
                log.info("parameters changed: %s", schemas.canonical_json(msg["params"]).decode())
        return outs

    def handle(self, item) -> None:
        """One input: a query is answered, a sample checked and stepped."""
        if isinstance(item, zenoh.Query):
            with item:   # the query is finalised on exit, so the asker's get returns at once
                self._handle_query(item)
            return
        parsed = self.check(item)
        if parsed is not None:
            self.take(parsed)

    def check(self, item: tuple[str, bytes]) -> tuple[str, dict] | None:
        """A sample's payload parsed and checked against its schema; None (refused, counted) if bad."""
        name, data = item
        try:
            return name, (payload.parse(data) if name == "params_brain" else payload.decode(name, data))
        except payload.PayloadError as exc:
            self._refuse(name, exc.reason, str(exc))
        except schemas.MessageError as exc:
            self._refuse(name, exc.code, str(exc))
        return None

    def take(self, parsed: tuple[str, dict]) -> None:
        name, msg = parsed
        self.inputs[name] = self.inputs.get(name, 0) + 1
        self._step([parsed])

    def _refuse(self, name: str, reason: str, detail: str) -> None:
        line = self.refusals.refuse(name, reason, detail, time.monotonic_ns())
        if line:
            log.warning("%s", line)

    def _publish_stats(self) -> None:
        now = time.monotonic()
        if now - self._stats_at < STATS_EVERY_S:
            return
        self._stats_at = now
        msg = {"stamp_ns": time.time_ns(), "seq": self._stats_seq, "inputs": dict(sorted(self.inputs.items())),
               "refused": self.refusals.as_dict(), "skipped": dict(sorted(self.skipped.items()))}
        self._stats_seq += 1
        self._publishers["brain_stats"].put(schemas.canonical_json(schemas.validate("brain_stats", msg)))

    def run(self, duration_s: float | None = None) -> None:
        deadline = None if duration_s is None else time.monotonic() + duration_s
        try:
            self._loop(deadline)
        finally:
            faulthandler.cancel_dump_traceback_later()

    def _loop(self, deadline: float | None) -> None:
        armed = 0.0
        while not self._stop.is_set():
            if time.monotonic() - armed >= 1.0:  # re-armed once a second: arming costs a few hundred us
                _arm_stack_dump()
                armed = time.monotonic()
            self._publish_stats()
            timeout = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
            if timeout <= 0:
                break
            try:
                batch = [self.inbox.get(timeout=timeout)]
            except queue.Empty:
                continue
            while True:  # everything waiting, so a frame that a newer one overtook is passed over
                try:
                    batch.append(self.inbox.get_nowait())
                except queue.Empty:
                    break
            # every payload checked (a bad one is counted even if a newer frame overtakes it), then
            # of the good sensor frames only the newest is acted on
            checked = [item if isinstance(item, zenoh.Query) else self._safely(self.check, item) for item in batch]
            batch, skipped = newest_only([item for item in checked if item is not None])
            for name, n in skipped.items():
                self.skipped[name] = self.skipped.get(name, 0) + n
            for item in batch:
                self._safely(self.handle if isinstance(item, zenoh.Query) else self.take, item)
            del batch, checked

    def _safely(self, step, item):
        try:
            return step(item)
        except Exception as exc:  # a bug must not take the node down: counted, logged, next input
            name = "params_brain" if isinstance(item, zenoh.Query) else item[0]
            self._refuse(name, "internal_error", f"{type(exc).__name__}: {exc}")
            log.debug("input failed", exc_info=True)
            return None

    def stop(self) -> None:
        self._stop.set()

    def write_map(self) -> bool:
        """Write the brain's map to `save_map` (if given and the map holds a visited tile: a brain
        stopped before it explored leaves an earlier file alone); a failure is logged, never raised."""
        if self.save_map is None or not self.state.tile_map.visited:
            return False
        try:
            mapfile.save(self.save_map, self.state.tile_map, self.state.geo.tile_m)
        except mapfile.MapFileError as exc:
            log.error("%s", exc)
            return False
        log.info("map written to %s (%d tiles visited)", self.save_map, len(self.state.tile_map.visited))
        return True

    def close(self) -> None:
        self.write_map()
        self._token.undeclare()
        self.session.close()
