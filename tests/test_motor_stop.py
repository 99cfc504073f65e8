"""A stop in the middle of a step, judged by the simulator's truth.

The in-process simulator (both firmwares in the loop) and the edge logic on its clock: the robot
walks forward under console commands at 10 Hz and is stopped at several phases of its step, by a
stop command (the edge sends the stop frame at once) and by the edge's deadman (no command for
500 ms). After each stop frame on the motor bus the body must be at rest within 0.1 s
(hexwire.sim.rest: within 2 mm and 0.01 rad of where it stays), with all six feet carrying it,
and the robot must walk on when commands come again."""

from __future__ import annotations

import pytest

from hexwire import schemas
from hexwire.edge.buses import SimBus
from hexwire.edge.clock import SimClock
from hexwire.edge.config import UNITS, EdgeConfig
from hexwire.edge.core import Message, Publish
from hexwire.edge.runner import EdgeRunner
from hexwire.sim.rest import moving_at, rest_since_ns
from hexwire.sim.simulator import Simulator

from sim_helpers import MAZES, is_stop_frame, need_host_libs

STOP_BOUND_NS = 100_000_000          # body at rest this soon after the stop frame
COMMAND_PERIOD_NS = 100_000_000      # the commander's 10 Hz
SAMPLE_NS = 5_000_000                # truth sampled at least this often (physics runs every 10 ms)
FRAME_KEY = schemas.key("spi_frame", "hex1", unit="motor")


class Stack:
    """Simulator and edge on the simulated clock, driven the way `hexwire scenario` drives them,
    keeping the true pose and the stop frames sent to the motor unit."""

    def __init__(self):
        need_host_libs()
        self.sim = Simulator(MAZES / "corridor.maze", seed=0)
        self.clock = SimClock(self.sim)
        cfg = EdgeConfig.defaults(sensor_hz=20)
        self.deadman_ns = cfg.deadman_ms * 1_000_000
        self.edge = EdgeRunner({u: SimBus(self.sim, u, cfg.spi_hz) for u in UNITS}, self.clock, cfg)
        self.seq = 0
        self.trace: list[tuple[int, float, float, float]] = []
        self.stop_frames: list[int] = []
        self.last_command_ns: int | None = None

    def now(self) -> int:
        return self.clock.now_ns()

    def command(self, x: float) -> Message:
        self.seq += 1
        self.last_command_ns = self.now()
        return Message("cmd_walk", {"stamp_ns": self.now(), "seq": self.seq, "x": x, "y": 0.0,
                                    "rotation": 0.0, "source": "console"})

    def run(self, seconds: float, walk_x: float | None = None, first: list | None = None, until=None) -> None:
        """Run for `seconds` or until until() holds; with walk_x, commanding that walk every
        100 ms from now."""
        end, due, pending = self.now() + int(seconds * 1e9), self.now(), list(first or [])
        while self.now() < end and not (until is not None and until()):
            if walk_x is not None and self.now() >= due:
                pending.append(self.command(walk_x))
                due += COMMAND_PERIOD_NS
            for out in self.edge.step(pending):
                if (isinstance(out, Publish) and out.key == FRAME_KEY and out.payload["message"] == "walk"
                        and is_stop_frame(out.payload["bytes"])):
                    self.stop_frames.append(out.payload["stamp_ns"])
            pending = []
            t = self.sim.truth()
            self.trace.append((self.now(), t["x"], t["y"], t["heading"]))
            wake = self.edge.next_wake_ns()
            if walk_x is not None:
                wake = min(wake, due)
            self.clock.wait_until(min(max(wake, self.now() + 1), self.now() + SAMPLE_NS, end))

    def boot(self) -> None:
        self.run(2.0)
        while self.sim.motor.state_name() != "ready":
            assert self.sim.time_s < 10.0, f"the motor unit is still in {self.sim.motor.state_name()}"
            self.run(0.05)

    def walk_into_a_step(self, walk_x: float, then_s: float) -> None:
        """Walk until a step lifts its tripod (all six feet down first), then then_s more."""
        self.run(2.0, walk_x=walk_x, until=self.sim.feet_down)
        self.run(2.0, walk_x=walk_x, until=lambda: not self.sim.feet_down())
        assert not self.sim.feet_down(), "no step began"
        self.run(then_s, walk_x=walk_x)

    def stop_after(self, since_ns: int) -> dict:
        """The stop that followed since_ns: the stop frame, when the body came to rest, whether it
        was moving when the frame went out, and whether the feet are all down now."""
        frames = [t for t in self.stop_frames if t >= since_ns]
        assert frames, "no stop frame reached the motor bus"
        frame = frames[0]
        trace = [p for p in self.trace if p[0] >= since_ns - 50_000_000]
        return {"frame_ns": frame, "rest_ns": rest_since_ns(trace), "moving": moving_at(trace, frame),
                "feet_down": self.sim.feet_down()}


@pytest.fixture(scope="module")
def stack():
    s = Stack()
    s.boot()
    return s


# A step takes about 0.65 s of simulated time from the moment its tripod lifts (lift 0.15 s, carry
# 0.4 s, lowering 0.1 s): stops this long after that moment come in every phase.
OFFSETS_S = [0.05 * k for k in range(14)]


def test_a_stop_command_mid_step_ends_body_motion_within_a_tenth_of_a_second(stack):
    moving_stops = 0
    for offset in OFFSETS_S:
        stack.walk_into_a_step(1.0, offset)
        sent = stack.now()
        stack.run(1.0, first=[stack.command(0.0)])
        got = stack.stop_after(sent)
        assert got["frame_ns"] - sent < 20_000_000, "the edge sends a stop command at once"
        assert got["rest_ns"] - got["frame_ns"] <= STOP_BOUND_NS, (offset, got)
        assert got["feet_down"], offset
        moving_stops += got["moving"]
    # the carry is half the step: so many stops came while the body moved
    assert moving_stops >= len(OFFSETS_S) // 3
    x0 = stack.sim.truth()["x"]
    stack.run(2.0, walk_x=1.0)  # and it walks on from where the feet were set down
    assert stack.sim.truth()["x"] > x0 + 0.1
    assert stack.sim.truth()["collisions"] == 0


def test_the_edge_deadman_stop_ends_body_motion_within_a_tenth_of_a_second(stack):
    moving_stops = 0
    for offset in (0.0, 0.15, 0.3):
        stack.walk_into_a_step(-1.0, offset)  # backward: back towards the start cell
        last = stack.last_command_ns
        stack.run(1.5)
        got = stack.stop_after(last)
        assert stack.deadman_ns <= got["frame_ns"] - last <= stack.deadman_ns + 50_000_000
        assert got["rest_ns"] - got["frame_ns"] <= STOP_BOUND_NS, (offset, got)
        assert got["rest_ns"] - last <= stack.deadman_ns + STOP_BOUND_NS
        assert got["feet_down"]
        moving_stops += got["moving"]
    assert moving_stops >= 1
