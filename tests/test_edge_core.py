"""The edge logic (core + runner) on a virtual clock over scripted buses: mode arbitration, the
deadman, liveliness, validation, the polling schedule, stats, and faults end to end."""

import itertools
import random

import pytest

from hexwire import schemas
from hexwire.edge.clock import ManualClock
from hexwire.edge.config import EdgeConfig
from hexwire.edge.core import ButtonPress, Liveliness, Log, Message, Publish
from hexwire.edge.runner import EdgeRunner
from hexwire.edge.scripted import FakeMotorUnit, FakeSensorUnit, Fault, scripted_buses
from hexwire.ground import ground_ahead

MS = 1_000_000
STOP_MANUAL = bytes.fromhex("7F 7F 7F 00")


def walk(x=0.0, y=0.0, rotation=0.0, source="console", seq=0, stamp_ns=None):
    """A walk command; stamp_ns None: stamped with the edge's clock when it is delivered (fresh)."""
    return Message("cmd_walk", {"stamp_ns": stamp_ns, "seq": seq, "x": x, "y": y, "rotation": rotation, "source": source})


def fresh(item, now_ns):
    """`item` with a stamp_ns of None stamped `now_ns`, as a commander next to the edge stamps it."""
    if isinstance(item, Message) and isinstance(item.payload, dict) and item.payload.get("stamp_ns", 0) is None:
        return Message(item.name, {**item.payload, "stamp_ns": now_ns}, item.role)
    return item


def mode_set(auto, source="console"):
    return Message("mode_set", {"stamp_ns": 0, "seq": 0, "auto": auto, "source": source})


class Edge:
    def __init__(self, **cfg):
        self.cfg = EdgeConfig.defaults(**cfg)
        self.clock = ManualClock()
        self.sensor, self.motor = FakeSensorUnit(), FakeMotorUnit()
        self.buses = scripted_buses(self.clock, self.cfg.spi_hz, sensor=self.sensor, motor=self.motor)
        self.runner = EdgeRunner(self.buses, self.clock, self.cfg)
        self.out: list = []
        self.walk_log: list = []  # (time, payload) of each walk frame the motor unit took, when it took it
        take = self.motor.on_frame

        def on_frame(message_id, payload):
            taken = take(message_id, payload)
            if taken and self.motor.received[-1][0] == "walk":
                self.walk_log.append((self.clock.now_ns(), bytes(payload)))
            return taken
        self.motor.on_frame = on_frame

    def run(self, seconds, at=()):
        """Run for `seconds`; `at` is [(t_s from now, input)], delivered when the clock passes t."""
        start = self.clock.now_ns()
        todo = sorted(((start + int(t * 1e9), i, item) for i, (t, item) in enumerate(at)), key=lambda e: e[:2])
        end = start + int(seconds * 1e9)
        while self.clock.now_ns() < end:
            now = self.clock.now_ns()
            inputs = [fresh(item, now) for t, _, item in todo if t <= now]
            todo = [e for e in todo if e[0] > now]
            self.out += self.runner.step(inputs)
            wake = min([self.runner.next_wake_ns(), end] + [t for t, _, _ in todo[:1]])
            self.clock.wait_until(wake)

    def published(self, name, **parts):
        key = schemas.key(name, self.cfg.robot, **parts)
        return [o.payload for o in self.out if isinstance(o, Publish) and o.key == key]

    def logs(self):
        return [o.text for o in self.out if isinstance(o, Log)]

    def stats(self):
        return self.published("edge_stats")[-1]


def test_every_published_message_fits_its_schema_and_counts_its_own_seq():
    e = Edge()
    e.run(2.5, at=[(0.1, walk(0.5)), (0.2, walk(0.5, seq=1))])
    by_key = {}
    for o in e.out:
        if isinstance(o, Publish):
            name = next(k["name"] for k in schemas.load("keys.json")["keys"]
                        if schemas.key(k["name"], "hex1", **({"unit": o.key.split("/")[3]} if k["name"] == "spi_frame" else {})) == o.key)
            schemas.validate(name, o.payload)
            by_key.setdefault(o.key, []).append(o.payload["seq"])
    assert all(seqs == list(range(len(seqs))) for seqs in by_key.values())
    assert {"hex/hex1/sensor/ranges", "hex/hex1/sensor/corridor", "hex/hex1/motor/status", "hex/hex1/mode",
            "hex/hex1/edge/stats", "hex/hex1/spi/sensor/frame", "hex/hex1/spi/motor/frame"} <= set(by_key)


def test_starts_manual_and_stopped():
    e = Edge()
    e.run(0.05)
    assert e.published("mode")[0]["auto"] is False
    assert e.motor.walks()[0] == STOP_MANUAL


def test_manual_mode_forwards_the_console_and_drops_the_brain():
    e = Edge()
    e.run(0.3, at=[(0.05, walk(1.0, source="console")), (0.1, walk(-1.0, source="brain")),
                   (0.15, walk(-1.0, source="brain", seq=1))])
    assert bytes.fromhex("FF 7F 7F 00") in e.motor.walks()
    assert all(w[0] != 0x00 for w in e.motor.walks())  # x = -1 never reached the motor unit
    assert e.runner.core.dropped == 2
    assert sum("dropped cmd_walk from brain" in t for t in e.logs()) == 1  # logged once per cause


def test_auto_mode_forwards_the_brain_and_drops_the_console():
    e = Edge()
    e.run(0.3, at=[(0.01, mode_set(True)), (0.05, walk(1.0, source="brain")), (0.1, walk(-1.0, source="console"))])
    assert e.motor.walks()[-1] == bytes.fromhex("FF 7F 7F 01")
    assert bytes.fromhex("00 7F 7F 01") not in e.motor.walks()
    assert e.runner.core.errors["cmd_walk.wrong_mode"] == 1


def test_a_mode_change_stops_the_robot_before_anything_else():
    e = Edge()
    e.run(0.2, at=[(0.0, walk(1.0, 0.5, 0.2))])
    assert e.motor.walks()[-1] != STOP_MANUAL
    seen = len(e.motor.walks())
    # the mode change and a brain command arrive together: the stop must still go first
    e.run(0.2, at=[(0.0, mode_set(True)), (0.0, walk(0.8, source="brain"))])
    after = e.motor.walks()[seen:]
    assert after[0] == STOP_MANUAL  # x = y = rotation = 0 (byte 127), not the raw zeros of 2016
    assert after[1] == bytes.fromhex("E5 7F 7F 01")  # 0.8 -> 229
    mode = e.published("mode")[-1]
    assert mode["auto"] is True and "robot stopped first" in mode["reason"]


def test_the_button_toggles_the_mode():
    e = Edge()
    e.run(0.1, at=[(0.0, ButtonPress())])
    assert e.runner.core.auto is True
    assert e.published("mode")[-1]["reason"].startswith("button asked for auto")


def test_deadman_stops_within_deadman_plus_one_poll_period():
    e = Edge()
    e.run(1.5, at=[(0.1, walk(0.6)), (0.2, walk(0.6, seq=1))])
    last_cmd = e.clock.now_ns() - int(1.3e9)
    moving = [(t, p) for t, p in e.walk_log if p != STOP_MANUAL]
    stops = [t for t, p in e.walk_log if p == STOP_MANUAL and t > moving[-1][0]]
    assert stops, "the robot was never stopped"
    poll_period = max(e.cfg.keepalive_ms, 1000 / e.cfg.busy_hz) * MS
    assert last_cmd + e.cfg.deadman_ms * MS <= stops[0] <= last_cmd + e.cfg.deadman_ms * MS + poll_period
    assert any("deadman: no fresh walk command from the console for 500 ms" in m["reason"] for m in e.published("mode"))
    assert e.runner.core.errors["deadman_stop"] == 1


def test_deadman_does_not_fire_while_commands_keep_coming():
    e = Edge(deadman_ms=300)
    e.run(2.0, at=[(0.1 * i, walk(0.4, seq=i)) for i in range(20)])
    assert e.runner.core.errors["deadman_stop"] == 0
    assert STOP_MANUAL not in [p for t, p in e.walk_log[1:]]


def test_commanding_node_gone_stops_the_robot():
    e = Edge()
    token = "hex/hex1/alive/console/laptop"
    e.run(0.3, at=[(0.0, Liveliness(token, True)), (0.05, walk(0.7)), (0.1, Liveliness("hex/hex1/alive/brain/pi", False)),
                   (0.15, walk(0.7, seq=1))])
    assert e.motor.walks()[-1] != STOP_MANUAL  # another role's token going is not the commander's
    e.run(0.1, at=[(0.0, Liveliness(token, False))])
    assert e.motor.walks()[-1] == STOP_MANUAL
    assert "the console node 'laptop' went away" in e.published("mode")[-1]["reason"]


@pytest.mark.parametrize("payload,field", [
    (b'{"stamp_ns":0,"seq":0,"x":1.5,"y":0,"rotation":0,"source":"console"}', "x"),
    (b'{"stamp_ns":0,"seq":0,"x":NaN,"y":0,"rotation":0,"source":"console"}', "(payload)"),
    ({"stamp_ns": 0, "seq": 0, "x": float("nan"), "y": 0, "rotation": 0, "source": "console"}, "x"),
    (b'{"stamp_ns":0,"seq":0,"x":0.5,"y":0,"source":"console"}', "rotation"),
    (b'{"stamp_ns":0,"seq":0,"x":0.5,"y":0,"rotation":0,"source":"console","turbo":1}', "turbo"),
    (b"\xff\xfe", "(payload)"),
])
def test_bad_input_is_refused_logged_once_counted_and_never_sent(payload, field):
    e = Edge()
    e.run(0.3, at=[(0.05, Message("cmd_walk", payload)), (0.1, Message("cmd_walk", payload))])
    assert set(e.motor.walks()) == {STOP_MANUAL}
    refused = {k: n for k, n in e.runner.core.errors.items() if k.startswith("cmd_walk.refused.")}
    assert sum(refused.values()) == 2 and len(refused) == 1 and e.runner.core.dropped == 2
    refusals = [t for t in e.logs() if t.startswith("refused")]
    assert len(refusals) == 1 and f"field '{field}'" in refusals[0]


def test_commands_go_out_when_they_change_and_repeat_as_keepalive():
    e = Edge()
    e.run(1.0, at=[(0.1 * i, walk(0.3, seq=i)) for i in range(10)])  # the same command ten times
    moving = [t for t, p in e.walk_log if p != STOP_MANUAL]
    gaps = [(b - a) / MS for a, b in zip(moving, moving[1:])]
    assert len(moving) == pytest.approx(1000 / e.cfg.keepalive_ms, abs=1)
    # a sensor poll and the longest motor poll (servo status), ms, in v2 form: garbage byte, request
    # (start, type, ID, CRC), ACK slot, reply (start, type, length, payload, CRC)
    one_transaction_each = ((1 + 5 + 1 + 12) + (1 + 5 + 1 + 24)) * 8 / e.cfg.spi_hz * 1000
    assert all(e.cfg.keepalive_ms <= g < e.cfg.keepalive_ms + one_transaction_each for g in gaps)
    t0 = e.clock.now_ns()
    e.run(0.05, at=[(0.0, walk(-0.3, seq=11))])  # a change goes out at once, not at the next keep-alive
    assert e.walk_log[-1][1] == bytes.fromhex("59 7F 7F 00")
    assert e.walk_log[-1][0] - t0 < one_transaction_each * MS


def test_servo_speed_and_neutral_reach_the_motor_unit_and_neutral_stops():
    e = Edge()
    e.run(0.3, at=[(0.0, walk(0.5)), (0.05, Message("cmd_servo_speed", {"stamp_ns": 0, "seq": 0, "speed": 200, "source": "console"})),
                   (0.1, Message("cmd_neutral", {"stamp_ns": 0, "seq": 0, "source": "console"}))])
    names = [n for n, _ in e.motor.received]
    assert ("set_servo_speed", bytes([200, 0])) in e.motor.received
    assert "return_to_neutral" in names
    assert e.motor.walks()[-1] == STOP_MANUAL


def servo_speed(speed, source):
    return Message("cmd_servo_speed", {"stamp_ns": 0, "seq": 0, "speed": speed, "source": source})


def speeds_sent(e):
    return [int.from_bytes(p, "little") for n, p in e.motor.received if n == "set_servo_speed"]


def test_leaving_auto_gives_the_operators_servo_speed_back():
    e = Edge()
    e.run(1.0, at=[(0.0, servo_speed(300, "console")), (0.1, mode_set(True)), (0.2, servo_speed(511, "brain")),
                   (0.3, servo_speed(100, "console")),   # refused in auto: the brain commands
                   (0.5, mode_set(False))])
    assert speeds_sent(e) == [300, 511, 300]
    # the Stop out of auto too; with no speed from the console, the motor unit's default comes back
    e = Edge()
    e.run(1.0, at=[(0.1, mode_set(True)), (0.2, servo_speed(511, "brain")),
                   (0.5, Message("cmd_stop", {"stamp_ns": 0, "seq": 0, "engaged": True, "source": "console"}))])
    assert speeds_sent(e) == [511, schemas.robot()["motor"]["servo_speed"]["default"]]


def test_sensor_polls_as_fast_as_the_bus_allows_and_motor_status_at_its_rate():
    e = Edge(poll_schedule="bus-ceiling")  # the schedule before issue 17, kept for comparison
    assert e.cfg.sensor_hz == 0
    e.run(3.2)
    s = e.stats()
    sensor_poll_s = (1 + 5 + 1 + 12) * 8 / e.cfg.spi_hz  # one sensor_data transaction at 25 kHz, v2 form
    assert 0.85 / sensor_poll_s < s["poll_hz"]["sensor"] < 1.0 / sensor_poll_s
    assert s["bus_use"]["sensor"] > 0.9
    assert s["poll_hz"]["motor"] == pytest.approx(e.cfg.busy_hz + e.cfg.servo_status_hz + e.cfg.debug_hz, abs=1)
    assert len(e.published("edge_stats")) == 3
    assert len(e.published("motor_status")) == pytest.approx(3.2 * e.cfg.busy_hz, abs=2)


def test_the_default_schedule_polls_as_often_as_the_units_deliver():
    e = Edge()
    rates = schemas.robot()["edge"]["poll_schedules"]["units"]
    assert e.cfg.poll_schedule == "units" and e.cfg.sensor_hz == rates["sensor_hz"] > 0
    e.run(3.2)
    s = e.stats()
    assert s["poll_hz"]["sensor"] == pytest.approx(rates["sensor_hz"] + rates["corridor_hz"], abs=1)
    # no strict rotation can be under way: the busy flag at its idle rate
    assert s["poll_hz"]["motor"] == pytest.approx(rates["busy_idle_hz"] + rates["servo_status_hz"] + rates["debug_hz"], abs=1)
    assert len(e.published("sensor_ranges")) == pytest.approx(3.2 * rates["sensor_hz"], abs=2)


def test_the_ground_ahead_goes_with_every_sensor_frame_on_its_stamp_and_is_unknown_when_the_down_ir_is_out():
    e = Edge()
    e.run(0.5)
    e.sensor.set((255, 33, 35, 41, 255), 385)  # the down IR out of range
    e.run(0.5)
    ranges, ground = e.published("sensor_ranges"), e.published("sensor_ground")
    assert len(ranges) > 15 and [g["stamp_ns"] for g in ground] == [r["stamp_ns"] for r in ranges]
    seen = {(r["ir_down"], g["height_m"], g["ahead_m"], g["unit"]) for r, g in zip(ranges, ground)}
    assert seen == {(0.12, *ground_ahead(0.12), "m"), (None, None, None, "m")}


def _status_times(e, since_ns):
    return [m["stamp_ns"] for m in e.published("motor_status") if m["stamp_ns"] >= since_ns]


def test_the_busy_flag_is_polled_fast_from_a_rotation_frame_until_the_rotation_is_over():
    e = Edge()
    e.run(1.5, at=[(0.0, mode_set(True)), (0.1, walk(0.5, source="brain"))])  # walking: no rotation
    t0 = e.clock.now_ns()
    e.run(2.0)
    assert len(_status_times(e, t0)) == pytest.approx(2.0 * e.cfg.busy_idle_hz, abs=1)
    # a strict rotation: the auto form, x and y zero; the unit raises its flag for 1 s
    e.run(0.05, at=[(0.0, walk(rotation=0.5, source="brain"))])
    t1 = e.clock.now_ns()
    e.motor.busy = True
    e.run(1.0, at=[(0.1 * i, walk(source="brain", seq=i)) for i in range(10)])  # the brain waits it out
    e.motor.busy = False
    e.run(0.3, at=[(0.1 * i, walk(source="brain", seq=10 + i)) for i in range(3)])
    fast = _status_times(e, t1)
    assert len(fast) == pytest.approx(1.3 * e.cfg.busy_hz, abs=2)
    assert max(b - a for a, b in itertools.pairwise(fast)) <= 1e9 / e.cfg.busy_hz + 5 * MS
    # over: the idle rate again (no rise can come without another rotation frame)
    t2 = e.clock.now_ns()
    e.run(2.0, at=[(0.1 * i, walk(source="brain", seq=20 + i)) for i in range(20)])
    assert len(_status_times(e, t2)) == pytest.approx(2.0 * e.cfg.busy_idle_hz, abs=1)


def test_a_rotation_frame_whose_flag_never_rises_is_watched_for_busy_watch_polls():
    e = Edge()
    e.run(1.0, at=[(0.0, mode_set(True))])
    e.run(0.02, at=[(0.0, walk(rotation=-0.25, source="brain"))])
    t1 = e.clock.now_ns()
    e.run(3.0, at=[(0.1 * i, walk(source="brain", seq=i)) for i in range(30)])
    times = _status_times(e, t1)
    watch = [t for t in times if t < t1 + e.cfg.busy_watch_polls * 1e9 / e.cfg.busy_hz + 50 * MS]
    assert len(watch) == pytest.approx(e.cfg.busy_watch_polls, abs=1)
    assert len(times) - len(watch) <= 3 * e.cfg.busy_idle_hz + 1


def test_manual_walks_never_open_the_busy_watch():
    e = Edge()
    e.run(0.5)
    t0 = e.clock.now_ns()
    e.run(2.0, at=[(0.1 * i, walk(rotation=0.5, seq=i)) for i in range(20)])  # the console turning by hand
    assert len(_status_times(e, t0)) == pytest.approx(2.0 * e.cfg.busy_idle_hz, abs=1)


def test_an_unknown_schedule_is_refused():
    with pytest.raises(ValueError, match="poll schedule 'fast'"):
        EdgeConfig.defaults(poll_schedule="fast")


def test_a_schedule_brings_its_rates_unless_a_rate_is_given():
    ceiling = schemas.robot()["edge"]["poll_schedules"]["bus-ceiling"]
    assert EdgeConfig.defaults(poll_schedule="bus-ceiling").sensor_hz == ceiling["sensor_hz"] == 0
    assert EdgeConfig.defaults().with_(poll_schedule="bus-ceiling").sensor_hz == 0
    assert EdgeConfig.defaults(poll_schedule="bus-ceiling", sensor_hz=50).sensor_hz == 50  # the scenario harness's way
    assert EdgeConfig.defaults(sensor_hz=50).poll_schedule == schemas.robot()["edge"]["poll_schedule"]


def test_a_configured_sensor_rate_is_kept():
    e = Edge(sensor_hz=40)
    e.run(2.1)
    assert e.stats()["poll_hz"]["sensor"] == pytest.approx(40 + e.cfg.corridor_hz, abs=1)  # sensor_data + corridor_data
    assert e.stats()["bus_use"]["sensor"] < 0.3  # 45 polls/s of 19 bytes: 0.27 of the bus


def test_debug_text_is_drained_at_once():
    e = Edge()
    e.motor.debug.extend(["boot", "scan 18", "stand"])
    e.run(0.7)
    assert [m["text"] for m in e.published("motor_debug")] == ["boot", "scan 18", "stand"]
    assert [m["unit_seq"] for m in e.published("motor_debug")] == [1, 2, 3]


@pytest.mark.parametrize("protocol", ["v2", "2016"])
def test_faults_end_to_end_nothing_wrong_published_nothing_retryable_lost(protocol):
    rng = random.Random(6)
    e = Edge(protocol=protocol, poll_schedule="bus-ceiling")  # as many transfers as the bus takes: many faults
    reply_type = 4 if protocol == "2016" else 8  # MISO index of a reply's type byte
    kinds = [Fault("refuse"), Fault("spi_off"), Fault("spi_off", off_byte=0xFF), Fault("flip_miso", index=-1, bit=3),
             Fault("flip_miso", index=reply_type, bit=0), Fault("flip_mosi", index=2, bit=5), Fault("noise_before", noise=b"\x87\x04")]
    injected = []
    for bus in e.buses.values():
        original = bus.xfer

        def xfer(mosi, bus=bus, original=original):
            if rng.random() < 0.15:
                injected.append(rng.choice(kinds))
                bus.inject(injected[-1])
            return original(mosi)
        bus.xfer = xfer
    commands = [(0.05 * i, walk(round(rng.uniform(-1, 1), 2), source="console", seq=i)) for i in range(40)]
    e.run(2.5, at=commands)
    truth = {"ir_down": 0.12, "ir_fl": 0.33, "ir_bl": 0.35, "ir_fr": 0.41, "ir_br": None, "lidar": 3.85}
    ranges = e.published("sensor_ranges")
    assert len(ranges) > 100
    assert all({k: v for k, v in r.items() if k not in ("stamp_ns", "seq")} == truth for r in ranges)
    assert all(m["busy_rotating"] is False for m in e.published("motor_status"))
    last = commands[-1][1].payload
    assert e.motor.walks()[-1] == bytes.fromhex("7F 7F 7F 00")  # the deadman, after the last command
    sent_x = [w[0] for w in e.motor.walks()]
    assert bytes([int(((round(last["x"] * 100) + 100) * 255 + 99) // 200)])[0] in sent_x  # the last command got through
    s = e.stats()
    crc = sum(v for k, v in s["errors"].items() if k.endswith(".reply_crc"))
    assert s["fails"] > 0 and s["retries"] > 0 and (crc > 0 if protocol == "v2" else s["parity_failures"] > 0)
    failed = sum(v for k, v in s["errors"].items() if k.split(".")[0] in ("sensor", "motor") and k.count(".") == 1
                 and not k.endswith(".v2_switched"))
    assert 0.6 * len(injected) < failed <= len(injected)  # a few faults hit bytes nobody reads


def test_a_walk_that_rounds_to_zero_is_not_motion_for_the_deadman():
    e = Edge()
    e.run(1.0, at=[(0.05, walk(0.004, -0.003, 0.002))])
    assert set(e.motor.walks()) == {STOP_MANUAL} and e.runner.core.errors["deadman_stop"] == 0


def stop(engaged=True, source="console", seq=0):
    return Message("cmd_stop", {"stamp_ns": 0, "seq": seq, "engaged": engaged, "source": source})


def test_stop_in_auto_goes_out_first_switches_to_manual_and_holds_every_walk():
    e = Edge()
    e.run(0.3, at=[(0.0, mode_set(True)), (0.05, walk(0.8, source="brain"))])
    assert e.motor.walks()[-1] == bytes.fromhex("E5 7F 7F 01")
    seen = len(e.motor.walks())
    # the Stop and a brain command arrive together; the brain and the console keep commanding
    e.run(1.0, at=[(0.0, stop()), (0.0, walk(0.8, source="brain", seq=1))]
          + [(0.1 * i, walk(0.8, source=src, seq=2 + i)) for i in range(1, 9) for src in ("brain", "console")])
    after = e.motor.walks()[seen:]
    assert after[0] == STOP_MANUAL and set(after) == {STOP_MANUAL}, after
    mode = e.published("mode")[-1]
    assert mode["auto"] is False and mode["stopped"] is True and "Stop engaged by the console" in mode["reason"]
    assert e.runner.core.errors["cmd_walk.stopped"] == 17
    assert sum("the Stop is engaged" in t for t in e.logs()) == 2  # once per source


def test_stop_latch_refuses_auto_and_neutral_until_released():
    e = Edge()
    e.run(0.2, at=[(0.0, stop(source="cli")), (0.05, mode_set(True)),
                   (0.12, Message("cmd_neutral", {"stamp_ns": 0, "seq": 0, "source": "console"}))])
    assert e.runner.core.auto is False and e.runner.core.stopped is True
    assert "neutral" not in [name for name, _ in e.motor.received]
    e.run(0.5, at=[(0.0, stop(False, source="cli"))])
    mode = e.published("mode")[-1]
    assert mode["stopped"] is False and mode["auto"] is False and "standing still" in mode["reason"]
    assert set(e.motor.walks()) == {STOP_MANUAL}  # released: still standing
    e.run(0.2, at=[(0.0, walk(0.5))])
    assert e.motor.walks()[-1] == bytes.fromhex("BF 7F 7F 00")  # a manual command walks again


def test_walking_again_after_the_deadman_clears_its_reason():
    e = Edge()
    e.run(1.2, at=[(0.1, walk(0.6))])
    assert e.published("mode")[-1]["reason"].startswith("deadman")
    e.run(0.1, at=[(0.0, walk(0.6, seq=1))])
    assert e.published("mode")[-1]["reason"] == "walking again on commands from the console"


@pytest.mark.parametrize("payload,reason", [
    (b"[" * 1000, "too_deep"), (b'{"stamp_ns":1,"seq":0,"x":NaN}', "non_finite"), (b"1e400", "non_finite"),
    (b"9" * 5000, "number_too_long"), (b"x" * 100_000, "too_large"), (b"", "not_json"), (b"\xff", "not_utf8"),
    (b'{"stamp_ns":0,"stamp_ns":0}', "duplicate_field"), (b"[]", "schema"),
])
def test_hostile_payloads_are_refused_by_reason_and_logged_at_most_once_per_few_seconds(payload, reason):
    e = Edge()
    e.run(2.0, at=[(0.01 * i, Message(name, payload)) for i in range(100) for name in ("cmd_walk", "cmd_stop")])
    for name in ("cmd_walk", "cmd_stop"):
        assert e.runner.core.errors[f"{name}.refused.{reason}"] == 100
    assert len([t for t in e.logs() if t.startswith("refused")]) == 2
    assert e.stats()["errors"]["cmd_walk.refused." + reason] == 100


@pytest.mark.parametrize("how", ["deadman", "liveliness"])
def test_a_commander_lost_mid_rotation_ends_the_rotation_with_a_manual_form_stop(how):
    e = Edge()
    e.run(0.1, at=[(0.0, Liveliness("hex/hex1/alive/brain/b1", True)), (0.01, mode_set(True)),
                   (0.05, walk(rotation=0.5, source="brain"))])
    e.motor.busy = True  # the motor unit is carrying out the strict rotation
    e.run(0.4, at=[(0.1 * i, walk(source="brain", seq=i)) for i in range(1, 4)])  # the brain waits with zeros
    seen = len(e.motor.walks())
    assert STOP_MANUAL not in e.motor.walks()[seen - 3:]
    if how == "deadman":
        e.run(1.0)
    else:
        e.run(0.1, at=[(0.0, Liveliness("hex/hex1/alive/brain/b1", False))])
    assert STOP_MANUAL in e.motor.walks()[seen:], e.motor.walks()[seen:]
    assert e.runner.core.errors["deadman_stop" if how == "deadman" else "liveliness_stop"] == 1
    e.run(2.0)  # once: not a stop every tick while the busy flag clears
    assert e.runner.core.errors["deadman_stop"] + e.runner.core.errors["liveliness_stop"] == 1


def test_under_the_secure_config_the_senders_role_decides_and_refusals_are_counted():
    """The router marks each command with its sender's role (hexwire/roles.py): an observer's walk
    and mode change, an unmarked walk and an operator claiming the brain's source move nothing and
    refresh no deadman; the brain's own walk drives in auto."""
    e = Edge(source_roles=True)

    def by(role, m):
        return Message(m.name, m.payload, role)

    e.run(1.0, at=[(0.1, by("observer", walk(1.0))), (0.2, by("observer", mode_set(True))), (0.3, walk(1.0)),
                   (0.4, by("operator", walk(1.0, source="brain"))), (0.5, by("brain", mode_set(True, "brain")))])
    assert not e.walk_log or all(p == STOP_MANUAL for _, p in e.walk_log)
    assert not e.runner.core.auto and e.runner.core.arbiter.last_walk_ns is None
    errors = e.runner.core.errors
    assert errors["cmd_walk.refused.role"] == 2 and errors["mode_set.refused.role"] == 1  # observer + unmarked
    assert errors["cmd_walk.refused.source_role"] == 1
    assert sum(n for k, n in errors.items() if k.startswith("mode_set.refused.")) == 2  # the brain's too
    assert any("only operator and brain may put cmd_walk" in t for t in e.logs())
    e.run(0.3, at=[(0.0, by("operator", mode_set(True))), (0.1, by("brain", walk(0.8, source="brain")))])
    assert e.runner.core.auto and e.runner.core.arbiter.walk == (0.8, 0.0, 0.0) and e.runner.core.arbiter.walk_source == "brain"
