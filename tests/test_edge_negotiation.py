"""The edge against both firmwares in process (the simulator's host builds, on its clock): v2 is
negotiated with each unit at start and again after a unit resets (a reset motor unit gets the
obstacle gait in force again), the robot walks on v2 frames, and the edge in 2016 form still drives
the same firmware."""

import pytest

from hexwire import schemas
from hexwire.edge.buses import SimBus
from hexwire.edge.clock import SimClock
from hexwire.edge.config import UNITS, EdgeConfig
from hexwire.edge.core import Message, Publish
from hexwire.edge.runner import EdgeRunner
from hexwire.maze import parse
from hexwire.sim.simulator import Simulator

from sim_helpers import need_host_libs

CORRIDOR = "# name: negotiation corridor\n# tile: 0.80\n+--+--+--+--+\n|>           \n+--+--+--+--+\n"


class Rig:
    def __init__(self, protocol: str):
        need_host_libs()
        self.sim = Simulator(parse(CORRIDOR, "negotiation.maze"), seed=2)
        self.clock = SimClock(self.sim)
        cfg = EdgeConfig.defaults(sensor_hz=50, protocol=protocol)
        self.edge = EdgeRunner({u: SimBus(self.sim, u, cfg.spi_hz) for u in UNITS}, self.clock, cfg)
        self.out = []

    def run(self, seconds: float, walk: tuple | None = None) -> None:
        end = self.clock.now_ns() + int(seconds * 1e9)
        seq = 0
        while self.clock.now_ns() < end:
            inputs = []
            if walk is not None:
                x, y, rot = walk
                inputs = [Message("cmd_walk", {"stamp_ns": self.clock.now_ns(), "seq": seq, "x": x, "y": y, "rotation": rot,
                                               "source": "console"})]
                seq += 1
            self.out += self.edge.step(inputs)
            wake = self.edge.next_wake_ns() if walk is None else self.clock.now_ns() + 100_000_000
            self.clock.wait_until(min(wake, end))

    def switched(self, unit: str) -> int:
        return self.edge.links[unit].stats.errors["v2_switched"]

    def published(self, name: str, **parts: str) -> list:
        key = schemas.key(name, "hex1", **parts)
        return [o.payload for o in self.out if isinstance(o, Publish) and o.key == key]


def test_v2_is_negotiated_at_start_and_again_after_a_unit_resets():
    r = Rig("v2")
    r.run(1.0)
    assert r.switched("motor") == 1 and r.switched("sensor") == 1
    ranges = len(r.published("sensor_ranges"))
    assert ranges > 30
    r.sim.restart("sensor")
    r.run(1.0)
    assert r.switched("sensor") == 2 and r.switched("motor") == 1
    assert len(r.published("sensor_ranges")) > ranges + 30  # nothing lost to the reset but a frame
    errors = r.edge.links["sensor"].stats.errors
    assert sum(errors.values()) - errors["v2_switched"] <= 2, errors
    gait = {"stamp_ns": r.clock.now_ns(), "seq": 0, "engaged": True, "source": "console"}
    r.out += r.edge.step([Message("cmd_obstacle_gait", gait)])
    r.run(1.0)
    def gait_texts():
        return [m["text"] for m in r.published("motor_debug") if m["text"].startswith("obstacle")]
    assert gait_texts() == ["obstacle gait on"] and r.published("mode")[-1]["obstacle_gait"] is True
    r.sim.restart("motor")
    r.run(1.0)
    assert r.switched("motor") == 2
    assert gait_texts() == ["obstacle gait on", "obstacle gait on"]  # the reset unit was given the gait again


def test_the_robot_walks_on_v2_frames_and_on_2016_frames():
    for protocol in ("v2", "2016"):
        r = Rig(protocol)
        r.run(6.0)  # boot, servo scan, stand-up
        x0 = r.sim.truth()["x"]
        r.run(4.0, walk=(1.0, 0.0, 0.0))
        assert r.sim.truth()["x"] - x0 > 0.1, protocol
        frames = [p for u in UNITS for p in r.published("spi_frame", unit=u) if p["direction"] == "mosi"]
        assert frames and all(p["bytes"].startswith("E5") == (protocol == "v2") for p in frames), protocol
        if protocol == "2016":
            assert r.switched("motor") == 0 and r.switched("sensor") == 0


@pytest.mark.parametrize("unit", UNITS)
def test_a_unit_in_v2_form_refuses_the_2016_frames_until_it_resets(unit):
    r = Rig("v2")
    r.run(0.3)
    request = bytes.fromhex("00 09 24 00" if unit == "sensor" else "00 09 03 00")
    assert r.sim.spi_transfer(unit, 25_000, request)[-1] == 0x35  # v2_fail
    r.clock.wait_until(r.clock.now_ns() + 30_000_000)  # quiet for longer than the stale time
    r.sim.restart(unit)
    assert r.sim.spi_transfer(unit, 25_000, request)[-1] == 0x0F  # 2016 ACK again
