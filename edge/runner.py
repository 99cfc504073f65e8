"""The edge logic without sockets or threads: the core plus one Link per unit, one step at a time.

Live, node.py feeds it zenoh inputs and publishes what it returns; in process (`hexwire scenario`)
the caller does the same with dicts, on the simulator's clock:

    clock = SimClock(sim)
    edge = EdgeRunner({u: SimBus(sim, u, hz) for u in UNITS}, clock, EdgeConfig.defaults())
    while ...:
        outputs = edge.step([Message("cmd_walk", {...}), ...])   # Publish and Log items
        clock.wait_until(edge.next_wake_ns())                    # or step again at once
"""

from __future__ import annotations

from typing import Callable, Iterable

from .buses import Bus
from .clock import Clock
from .config import UNITS, EdgeConfig
from .core import EdgeCore
from .messages import walk_frame
from .transactions import Job, Link


class EdgeRunner:
    def __init__(self, buses: dict[str, Bus], clock: Clock, cfg: EdgeConfig):
        missing = [u for u in UNITS if u not in buses]
        if missing:
            raise ValueError(f"no bus for the {', '.join(missing)} unit")
        self.cfg = cfg
        self.clock = clock
        self.core = EdgeCore(cfg)
        self.links = {u: Link(u, buses[u], clock, cfg) for u in UNITS}

    def link_stats(self) -> dict:
        return {u: link.stats for u, link in self.links.items()}

    def step(self, inputs: Iterable = (), emit: Callable[[list], None] | None = None,
             poll: Callable[[], list] | None = None) -> list:
        """Take the inputs, run the deadman and stats, then at most one transaction per unit
        (motor first: commands are the safety path). Returns the Publish and Log items, or hands
        them to `emit` as soon as each part is done (a live node publishes a reply before the
        next transaction starts) and returns [].

        `poll` (cfg.preempt; a live node's inbox): asked for inputs that came since, between
        transactions: after the motor transaction, and in manual mode inside the sensor poll,
        between its request (ACKed) and its reply, which are then two transfers of the same bytes
        (in auto mode the commands are the brain's, which come just after the ranges, between
        polls: the poll stays one transfer, one wake-up less a poll). When they leave a
        command waiting (core.command_waiting), the command goes out there, so it waits for at
        most the motor transaction or the part of the sensor poll under way; a last look comes after
        the sensor poll, before its reply is published. At most one such command before the sensor
        poll, one inside it and one after it: the sensor gets its poll every step and cannot be
        starved by a stream of commands. Without `poll` (in process, the golden
        recordings) the transfers are those of the old schedule."""
        core, outs = self.core, []
        now = self.clock.now_ns()
        for item in inputs:
            outs += core.on_input(item, now)
        outs += core.tick(now, self.link_stats())
        outs = self._transaction("motor", emit, outs)
        if poll is not None and self.cfg.preempt:
            outs = self._preempt(poll, emit, outs)
            if emit is not None and outs:
                emit(outs)
                outs = []
            box = [outs]

            def between() -> None:
                box[0] = self._preempt(poll, emit, box[0])
            sensor_outs = self._transaction("sensor", emit, [], None if core.auto else between)
            # and once more before the sensor's reply is published (a walk first, then the JSON)
            outs = self._preempt(poll, None, box[0] + sensor_outs)
        else:
            outs = self._transaction("sensor", emit, outs)
        if emit is not None:
            emit(outs)
            return []
        return outs

    def _preempt(self, poll: Callable[[], list], emit, outs: list) -> list:
        """Take what `poll` gives; a command it leaves waiting goes to the motor unit now."""
        late = poll()
        if not late:
            return outs
        now = self.clock.now_ns()
        for item in late:
            outs = outs + self.core.on_input(item, now)
        if self.core.command_waiting():
            outs = self._transaction("motor", emit, outs)
        return outs

    def _transaction(self, unit: str, emit, outs: list, between=None) -> list:
        """Hand `outs` to emit, then run unit's next job if its link is ready; returns what is
        still to emit (all of it without emit)."""
        if emit is not None and outs:
            emit(outs)
            outs = []
        link = self.links[unit]
        now = self.clock.now_ns()
        if link.ready_at_ns > now:
            return outs
        job = self.core.next_job(unit, now)
        if job is not None:
            res = link.run(job, between)
            outs = outs + self.core.on_result(unit, res, res.end_ns)
        return outs

    def next_wake_ns(self) -> int:
        """When step() next has work without new inputs."""
        t = self.core.next_tick_ns()
        for unit, link in self.links.items():
            due = self.core.next_due_ns(unit)
            if due is not None:
                t = min(t, max(due, link.ready_at_ns))
        return t

    def stop_robot(self) -> list:
        """On shutdown: one stop frame straight to the motor unit, retried within the policy."""
        link, outs = self.links["motor"], []
        job = Job("stop", walk_frame(0.0, 0.0, 0.0, self.core.auto))
        for _ in range(self.cfg.retries + 1):
            self.clock.wait_until(link.ready_at_ns)
            res = link.run(job)
            outs += self.core.on_result("motor", res, res.end_ns)
            if res.ok:
                break
        return outs

