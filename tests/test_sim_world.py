"""The simulator in-process with both firmwares in the loop: determinism, walking, turning,
sensor frames against the geometry, and bad requests."""

import hashlib
import math

import pytest

from hexwire import schemas
from hexwire.sim import SimError, Simulator
from sim_helpers import HZ, MAZES, Master2016, need_host_libs

ROBOT = schemas.robot()


@pytest.fixture(autouse=True)
def _libs():
    need_host_libs()


def master(sim):
    return Master2016(lambda unit, mosi: sim.spi_transfer(unit, HZ, mosi))


def walk_for(sim, m, seconds, x=1.0, y=0.0, rotation=0.0, every=0.1):
    end = sim.time_s + seconds
    while sim.time_s < end:
        assert m.walk(x, y, rotation) == 0x0F
        sim.advance(every)


def truth_trace_hash(seed, slip):
    sim = Simulator(MAZES / "corridor.maze", seed=seed, slip=slip)
    m = master(sim)
    h = hashlib.sha256()
    for k in range(60):
        if k >= 30:
            m.walk(1.0, 0.0, 0.01)
        sim.advance(0.1)
        h.update(schemas.canonical_json(schemas.validate("sim_truth", sim.truth(seq=k))))
    return h.hexdigest(), sim


def test_same_seed_same_truth_trace():
    a, sim = truth_trace_hash(seed=5, slip=0.05)
    b, _ = truth_trace_hash(seed=5, slip=0.05)
    c, _ = truth_trace_hash(seed=6, slip=0.05)
    assert a == b
    assert a != c
    assert sim.time_s > 6.0  # 60 steps of 0.1 s plus the transfers


def test_walks_forward_along_the_corridor_and_turns_on_the_spot():
    sim = Simulator(MAZES / "corridor.maze", seed=0)
    m = master(sim)
    sim.advance(4.0)  # boot, servo scan, stand up
    start = sim.truth()
    walk_for(sim, m, 6.0)
    walked = sim.truth()
    assert walked["x"] - start["x"] > 0.3
    assert abs(walked["y"] - start["y"]) < 0.1
    assert abs(walked["heading"] - start["heading"]) < 0.15
    # 2016's TURN_LEFT: rotation byte 179 (0.40) in auto mode, a strict rotation of 0.40 pi
    assert m.walk(0.0, 0.0, 0.40) == 0x0F
    busy, before = [], None
    for _ in range(100):  # the step under way ends first, then the rotation runs to completion
        sim.advance(0.1)
        busy.append(m.request("motor", 0x03)["busy"])
        if busy[-1] and before is None:
            before = sim.truth()
        if busy[-3:] == [True, False, False]:
            break
    assert before is not None and busy[-1] is False
    turned = sim.truth()
    dh = math.remainder(turned["heading"] - walked["heading"], 2 * math.pi)
    assert dh == pytest.approx(0.40 * math.pi, abs=0.2)
    assert math.hypot(turned["x"] - before["x"], turned["y"] - before["y"]) < 0.05
    s = sim.summary()
    assert s["collisions"] == 0 and s["path_length_m"] > 0.3 and not s["exited"]


def ir_tolerance(sensor):
    return sensor.distance_m * sensor.curve.accuracy + 0.01


def test_sensor_frames_match_the_geometry():
    sim = Simulator(MAZES / "l-turn.maze", seed=2)
    m = master(sim)
    sim.advance(4.0)
    frame = m.request("sensor", 0x24)
    truth = {s.name: s for s in sim.ir}
    for name in ("fl", "bl", "fr", "br", "down"):
        s = truth[name]
        got = frame[f"ir_{name}"]
        assert got is not None, name
        assert got == pytest.approx(s.distance_m, abs=ir_tolerance(s)), name
    # standing at the start cell's centre facing east, 2.7 m from the east wall
    lidar_true = sim.lidar.distance_m
    assert 2.5 < lidar_true < 2.9
    acc = ROBOT["sim"]["lidar"]["accuracy_cm"] / 100
    assert frame["lidar"] == pytest.approx(lidar_true, abs=acc + 0.01)
    corridor = m.request("sensor", 0x25)
    assert corridor["left"] == pytest.approx((frame["ir_fl"] + frame["ir_bl"]) / 2, abs=0.011)


def test_out_of_range_reads_as_invalid():
    sim = Simulator(MAZES / "corridor.maze", seed=0)
    m = master(sim)
    sim.advance(2.0)
    frame = m.request("sensor", 0x24)
    # looking out through the open exit: the LIDAR's no-return reading of 1 cm
    assert frame["lidar"] == pytest.approx(ROBOT["sensors"]["lidar"]["no_return_cm"] / 100)


def mask(ids):
    return sum(1 << (i - 1) for i in ids)


def test_servo_status_without_faults():
    sim = Simulator(MAZES / "corridor.maze", seed=0)
    sim.advance(3.0)
    status = master(sim).request("motor", 0x22)
    assert status["answering"] == mask(range(1, 19)) and status["duplicated"] == 0


def test_silent_and_duplicate_servos_show_in_the_servo_status():
    # servo 5 never answers; the servo at ID 8's joint carries ID 1 (the 2016 fault)
    sim = Simulator(MAZES / "corridor.maze", seed=0, faults={"silent": [5], "duplicate": {8: 1}})
    sim.advance(3.0)
    status = master(sim).request("motor", 0x22)
    assert status["answering"] & mask([5, 8]) == 0
    assert status["answering"] & mask(set(range(2, 19)) - {5, 8}) == mask(set(range(2, 19)) - {5, 8})
    assert status["duplicated"] & mask([1])


@pytest.mark.parametrize("unit, hz, mosi, words", [
    ("gyro", HZ, b"\x00", "unknown unit"),
    ("motor", 0, b"\x00", "positive"),
    ("sensor", 10_000_000, b"\x00", "above the sensor unit's SPI cap of 30000 Hz"),
    ("motor", 30_001, b"\x00", "above the motor unit's SPI cap"),
    ("motor", HZ, b"", "1..4096"),
    ("motor", HZ, bytes(4097), "1..4096"),
])
def test_bad_transfers_are_refused(unit, hz, mosi, words):
    sim = Simulator(MAZES / "corridor.maze")
    with pytest.raises(SimError, match=words):
        sim.spi_transfer(unit, hz, mosi)


def test_transfer_takes_its_time_on_the_simulated_clock():
    sim = Simulator(MAZES / "corridor.maze")
    sim.advance(0.5)
    t0 = sim.t_ns
    sim.spi_transfer("sensor", HZ, bytes(10))
    assert sim.t_ns - t0 == 10 * 8 * 1_000_000_000 // HZ


def test_bad_faults_are_refused():
    with pytest.raises(SimError, match="silent servo 19"):
        Simulator(MAZES / "corridor.maze", faults={"silent": [19]})
    with pytest.raises(SimError, match="unknown fault"):
        Simulator(MAZES / "corridor.maze", faults={"loose": [1]})


def test_walking_out_of_the_corridor_is_scored():
    sim = Simulator(MAZES / "corridor.maze", seed=4)
    m = master(sim)
    sim.advance(4.0)
    while not sim.exited and sim.time_s < 90:
        m.walk(1.0, 0.0, 0.0)
        sim.advance(0.2)
    s = sim.summary()
    assert s["exited"] and sim.truth()["exited"] and sim.truth()["x"] > 3.2
    assert s["collisions"] == 0
    assert 2.8 <= s["path_length_m"] < 3.3          # start cell centre to the exit line, and a little
    assert s["optimal_path_m"] == pytest.approx(2.8)
    assert 0.0 < s["rms_center_offset_m"] < 0.05
    assert 0.05 < s["min_wall_clearance_m"] < 0.3   # a back foot 0.18 m from the west wall, standing up at the start


def test_walls_stop_the_body_and_count_as_collisions():
    sim = Simulator(MAZES / "training.maze", seed=0)  # facing south, 1.2 m from the south wall
    m = master(sim)
    sim.advance(4.0)
    lowest = math.inf
    for _ in range(90):
        m.walk(1.0, 0.0, 0.0)
        sim.advance(0.2)
        lowest = min(lowest, sim.truth()["y"])
    front = max(p[0] for p in ROBOT["body"]["footprint"])
    assert front - 0.005 < lowest < front + 0.02  # pressed against the wall, not through it
    s = sim.summary()
    assert s["collisions"] >= 1 and s["min_wall_clearance_m"] == 0.0 and not s["exited"]


def test_a_unit_restarts_in_process():
    sim = Simulator(MAZES / "corridor.maze", seed=0)
    m = master(sim)
    sim.advance(5.0)
    packets = sim.bus.packets
    sim.restart("motor")
    sim.restart("sensor")
    sim.advance(4.0)  # the motor unit boots again: init writes, the servo scan, stand-up
    assert sim.bus.packets > packets
    assert master(sim).request("motor", 0x22)["answering"] == mask(range(1, 19))
    assert m.request("sensor", 0x24)["ir_fl"] is not None
    with pytest.raises(SimError, match="unknown unit"):
        sim.restart("brain")
