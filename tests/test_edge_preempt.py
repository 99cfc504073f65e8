"""Pre-emption (issue #17): a command that comes while a poll runs goes out before the next
transaction, so it waits for at most the one transaction under way; the sensor is not starved, and
without commands the frames are those of the old schedule. The real slave engine (edge/scripted.py)
on a virtual clock; `poll` is what the live node's inbox gives the runner between transactions."""

from __future__ import annotations

import random

from hexwire import schemas
from hexwire.edge.clock import ManualClock
from hexwire.edge.config import EdgeConfig
from hexwire.edge.core import Message, Publish
from hexwire.edge.messages import walk_frame
from hexwire.edge.runner import EdgeRunner
from hexwire.edge.scripted import scripted_buses
from hexwire.frame import to_v2

MS = 1_000_000


def mode_set(auto: bool) -> Message:
    return Message("mode_set", {"stamp_ns": 0, "seq": 0, "auto": auto, "source": "console"})


def walk(x: float, seq: int = 0) -> Message:
    """Stamped when it is put (Rig.run): a console next to the edge, on its clock."""
    return Message("cmd_walk", {"stamp_ns": None, "seq": seq, "x": x, "y": 0.0, "rotation": 0.0, "source": "console"})


def stamped(item, t_ns: int):
    if isinstance(item.payload, dict) and item.payload.get("stamp_ns", 0) is None:
        return Message(item.name, {**item.payload, "stamp_ns": t_ns}, item.role)
    return item


class Tap:
    """A bus that logs (end of transfer on the clock, MOSI) of every transfer."""

    def __init__(self, bus, clock, log: list):
        self.bus, self.clock, self.log, self.hz = bus, clock, log, bus.hz

    def xfer(self, mosi: bytes) -> bytes:
        miso = self.bus.xfer(mosi)
        self.log.append((self.clock.now_ns(), bytes(mosi)))
        return miso


class Rig:
    def __init__(self, preempt: bool, poll_schedule: str | None = None):
        self.cfg = EdgeConfig.defaults(preempt=preempt, poll_schedule=poll_schedule)
        self.clock = ManualClock()
        self.wire: dict[str, list] = {"motor": [], "sensor": []}
        buses = scripted_buses(self.clock, self.cfg.spi_hz)
        self.runner = EdgeRunner({u: Tap(b, self.clock, self.wire[u]) for u, b in buses.items()}, self.clock, self.cfg)
        self.out: list = []

    def run(self, seconds: float, at=(), use_poll: bool = True) -> None:
        """`at`: [(t_s from now, input)]; an input is there for the step, or for the runner's poll
        between transactions, once the clock has passed its time (as the live inbox is)."""
        start = self.clock.now_ns()
        todo = sorted((start + int(t * 1e9), i, item) for i, (t, item) in enumerate(at))
        end = start + int(seconds * 1e9)

        def due() -> list:
            nonlocal todo
            now = self.clock.now_ns()
            items = [stamped(item, t) for t, _, item in todo if t <= now]
            todo = [e for e in todo if e[0] > now]
            return items

        while self.clock.now_ns() < end:
            self.out += self.runner.step(due(), poll=due if use_poll else None)
            self.clock.wait_until(min([self.runner.next_wake_ns(), end] + [t for t, _, _ in todo[:1]]))

    def walk_ends(self, x: float) -> list[int]:
        frame = to_v2(walk_frame(x, 0.0, 0.0, False))
        return [t for t, mosi in self.wire["motor"] if mosi[1:1 + len(frame)] == frame]

    def ranges(self) -> list[dict]:
        key = schemas.key("sensor_ranges", self.cfg.robot)
        return [o.payload for o in self.out if isinstance(o, Publish) and o.key == key]


def transaction_ns(mosi_len: int, hz: int) -> int:
    return mosi_len * 8 * 1_000_000_000 // hz


def waits(preempt: bool, n: int = 120, poll_schedule: str | None = "bus-ceiling") -> list[tuple[int, int]]:
    """For each command (random phases against the poll cycle): (its wait, from arrival to its
    walk frame's end; the bound, the rest of the transfer under way at arrival + the walk's).
    On the bus-ceiling schedule by default: a bus always busy, the hardest case for pre-emption."""
    rig = Rig(preempt, poll_schedule)
    rig.run(0.3)  # negotiated, polling
    rng = random.Random(17)
    hz = rig.cfg.spi_hz
    walk_ns = transaction_ns(1 + len(to_v2(walk_frame(0.5, 0.0, 0.0, False))) + 1, hz)
    out = []
    for i in range(n):
        x = round(0.1 + 0.005 * (i % 150), 3) * (1 if i % 2 else -1)
        t0 = rig.clock.now_ns() + rng.randrange(0, 20 * MS)
        rig.run((t0 - rig.clock.now_ns()) / 1e9 + 0.03, at=[((t0 - rig.clock.now_ns()) / 1e9, walk(x, i))])
        ends = [t for t in rig.walk_ends(x) if t >= t0]
        assert ends, f"walk {x} never reached the motor bus"
        under_way = [end for end, mosi in rig.wire["motor"] + rig.wire["sensor"]
                     if end - transaction_ns(len(mosi), hz) < t0 < end]
        out.append((ends[0] - t0, (max(under_way) - t0 if under_way else 0) + walk_ns))
    return out


def test_a_command_waits_for_at_most_the_transaction_under_way():
    new, old = waits(preempt=True), waits(preempt=False)
    assert all(w <= bound for w, bound in new), [(w / MS, b / MS) for w, b in new if w > b]
    # the old schedule: a command that comes during a motor poll waits for the sensor's too
    assert sum(w > bound for w, bound in old) >= 3
    assert sum(w for w, _ in new) < sum(w for w, _ in old)


def test_on_the_default_schedule_a_command_waits_for_at_most_one_motor_transaction():
    # the bus is idle most of the time: most commands wait for nothing; the worst is the longest
    # motor poll (servo_status: garbage, request, ACK slot and a 25-byte reply) under way, then the walk
    hz = EdgeConfig.defaults().spi_hz
    walk_ns = transaction_ns(1 + len(to_v2(walk_frame(0.5, 0.0, 0.0, False))) + 1, hz)
    new = waits(preempt=True, poll_schedule=None)
    assert max(w for w, _ in new) <= transaction_ns(32, hz) + walk_ns
    assert sorted(w for w, _ in new)[len(new) // 2] <= walk_ns + transaction_ns(12, hz)


def test_a_stream_of_commands_does_not_starve_the_sensor():
    rig = Rig(preempt=True, poll_schedule="bus-ceiling")
    rig.run(0.3)
    n0 = len(rig.ranges())
    # a new walk every 2 ms for 1 s: every step could pre-empt
    rig.run(1.0, at=[(0.002 * i, walk(round(0.1 + 0.01 * (i % 80), 2), i)) for i in range(500)])
    assert len(rig.ranges()) - n0 >= 20 * 1.0 * 2  # well above the 20 Hz floor: at least every other slot


def test_a_stream_of_commands_leaves_the_default_schedule_its_sensor_rate():
    rig = Rig(preempt=True)
    rig.run(0.3)
    n0 = len(rig.ranges())
    rig.run(1.0, at=[(0.002 * i, walk(round(0.1 + 0.01 * (i % 80), 2), i)) for i in range(500)])
    assert len(rig.ranges()) - n0 >= 0.9 * rig.cfg.sensor_hz  # robot.json's promise, above the 20 Hz floor


def test_a_sensor_poll_is_split_for_the_console_in_manual_mode_only():
    # in auto mode the commands are the brain's, answers to the ranges: they come between polls
    for auto, transfers_per_poll in ((False, 2), (True, 1)):
        rig = Rig(preempt=True)
        rig.run(0.3, at=[(0.0, mode_set(auto))])
        n0, polls0 = len(rig.wire["sensor"]), rig.runner.link_stats()["sensor"].attempts
        rig.run(1.0)
        polls = rig.runner.link_stats()["sensor"].attempts - polls0
        assert polls >= rig.cfg.sensor_hz and len(rig.wire["sensor"]) - n0 == transfers_per_poll * polls


def test_without_commands_the_bytes_are_those_of_the_old_schedule():
    # with poll the sensor's request and reply are two transfers; the bytes on each bus are the same
    def frames(preempt: bool, use_poll: bool) -> dict:
        rig = Rig(preempt)
        rig.run(0.2, at=[(0.0, walk(0.4))])
        rig.run(1.0, use_poll=use_poll)
        return {u: b"".join(m for _, m in log) for u, log in rig.wire.items()}

    old = frames(False, use_poll=False)
    assert frames(True, use_poll=True) == old
    assert frames(True, use_poll=False) == old
