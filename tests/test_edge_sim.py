"""End to end against the simulator: `hexwire sim` (both firmwares in the loop, real time) and
`hexwire edge --bus sim` as processes, over real zenoh sessions on a private loopback hub; the edge
in v2 form (the default) and in 2016 form, so the 2016 frames stay tested end to end, and in v2
form against the AVR images under simavr (`hexwire sim --firmware avr`), live at real time."""

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hexwire import schemas
from hexwire.edge.config import EdgeConfig
from hexwire.edge.messages import walk_frame
from hexwire.frame import to_v2
from hexwire.ground import ground_ahead
from hexwire.zsession import open_session
from hexwire.maze import MAZES_DIR

from zenoh_helpers import free_port

MAZE = MAZES_DIR / "l-turn.maze"
HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
LIBS = Path(__file__).resolve().parents[1] / "build" / "host"
STOP = {"2016": walk_frame(0, 0, 0, False), "v2": to_v2(walk_frame(0, 0, 0, False))}
SENSOR_POLL_BYTES = {"2016": 1 + 2 + 1 + 9, "v2": 1 + 5 + 1 + 12}  # garbage, request, ACK slot, reply


class Watcher:
    def __init__(self):
        self.session = open_session()
        self.samples = []
        self.sub = self.session.declare_subscriber("hex/hex1/**", lambda s: self.samples.append(
            (time.monotonic(), str(s.key_expr), json.loads(s.payload.to_bytes()))))

    def of(self, suffix, since=0.0, until=float("inf")):
        return [(t, m) for t, k, m in list(self.samples) if k == f"hex/hex1/{suffix}" and since <= t <= until]

    def wait_for(self, suffix, pred=lambda m: True, timeout=10.0, since=0.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for t, m in self.of(suffix, since):
                if pred(m):
                    return t, m
            time.sleep(0.02)
        raise AssertionError(f"no {suffix} sample matching within {timeout} s")

    def put(self, name, body):
        self.session.put(schemas.key(name, "hex1"), schemas.canonical_json({"stamp_ns": time.monotonic_ns(), "seq": 0, **body}))


@pytest.fixture(scope="module", params=["v2", "2016", "v2-avr"])
def robot(request, tmp_path_factory):
    protocol, _, firmware = request.param.partition("-")
    if not (LIBS / "libsensor.so").exists() or not (LIBS / "libmotor.so").exists():
        pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
    spi_dir = tmp_path_factory.mktemp("spi")
    old = os.environ.get("HEXWIRE_ZENOH_PORT")
    os.environ["HEXWIRE_ZENOH_PORT"] = str(free_port())
    watcher = Watcher()  # the first session: the hub the others join
    procs = []
    try:  # whatever fails on the way up, every process started is stopped (a live edge left behind holds pytest)
        procs.append(subprocess.Popen(HEXWIRE + ["sim", "--maze", str(MAZE), "--spi-dir", str(spi_dir), "--duration",
                                                 "60", "--firmware", firmware or "host"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        deadline = time.monotonic() + 20
        while not (spi_dir / "spi1.0.sock").exists():
            assert time.monotonic() < deadline and procs[0].poll() is None, procs[0].stderr.read()
            time.sleep(0.05)
        procs.append(subprocess.Popen(HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", str(spi_dir), "--no-button",
                                                 "--node-id", "sim-test", "--protocol", protocol],
                                      stderr=subprocess.PIPE, text=True))
        watcher.protocol, watcher.firmware = protocol, firmware or "host"
        watcher.wait_for("sensor/ranges", timeout=20)
        yield watcher
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            p.wait(10)
        watcher.session.close()
        if old is None:
            del os.environ["HEXWIRE_ZENOH_PORT"]
        else:
            os.environ["HEXWIRE_ZENOH_PORT"] = old
    edge_log = procs[1].stderr.read()
    assert procs[1].returncode == 0 and "Traceback" not in edge_log, edge_log  # SIGTERM: a clean stop


def world_pace(robot, since, until):
    """simulated seconds per real second over a window, from the truth's simulated stamps"""
    truth = robot.of("sim/truth", since, until)
    assert len(truth) >= 2, f"no simulator truth between {since:.1f} and {until:.1f}"
    (ta, a), (tb, b) = truth[0], truth[-1]
    return (b["stamp_ns"] - a["stamp_ns"]) * 1e-9 / (tb - ta)


def test_sensor_ranges_arrive_at_the_promised_rate_and_match_the_maze(robot):
    t0 = time.monotonic()
    time.sleep(2.0)  # past the stand-up, whose plans keep the AVR world busiest
    got = [m for _, m in robot.of("sensor/ranges", since=t0 + 0.75, until=t0 + 1.75)]
    bus_limit = schemas.load("messages.json")["protocol"]["default_spi_hz"] / (SENSOR_POLL_BYTES[robot.protocol] * 8)
    promised = EdgeConfig.defaults().sensor_hz  # robot.json edge.poll_schedules[poll_schedule]
    assert 0 < promised < bus_limit
    # under simavr the world needs about a core to keep real time: on a busy machine it falls
    # behind (and says so), and the rate in real time with it, the more so as each answer then
    # waits for the simulator's slice in progress; below half real time this machine cannot run it
    pace = min(1.0, world_pace(robot, t0 + 0.5, t0 + 2.0))
    assert pace >= 0.5, f"the simulated world ran at {pace:.2f}x real time: this machine cannot run it live"
    floor = 0.5 if robot.firmware == "avr" else 0.9
    assert floor * promised * pace <= len(got) <= promised + 1, \
        (f"{len(got)} sensor frames/s, the edge promises {promised:g} (the world at {pace:.2f}x real time); "
         f"edge stats {robot.of('edge/stats')[-1][1] if robot.of('edge/stats') else None}, per quarter second: "
         f"{[len(robot.of('sensor/ranges', since=t0 + q / 4, until=t0 + (q + 1) / 4)) for q in range(8)]}")
    r = schemas.robot()
    tile = r["maze"]["tile_m"]
    side = tile / 2 - abs(r["sensors"]["ir"]["fl"]["y"])        # start cell centre to its north/south walls
    ahead = 4 * tile - (tile / 2 + r["sensors"]["lidar"]["x"])  # to the east wall of the first row
    ground = {m["stamp_ns"]: m for _, m in robot.of("sensor/ground", since=t0 + 0.5, until=t0 + 2.0)}
    for m in got:
        for k in ("ir_fl", "ir_bl", "ir_fr", "ir_br"):
            assert m[k] == pytest.approx(side, abs=0.05), (k, m)
        assert m["lidar"] == pytest.approx(ahead, abs=0.05)
        g = ground[m["stamp_ns"]]  # the ground ahead with every frame, on its stamp
        assert (g["height_m"], g["ahead_m"], g["unit"]) == (*ground_ahead(m["ir_down"]), "m"), (m, g)
    # standing (the stand-up is over 4 s into the simulation; it lowers and raises the body, and
    # the beam with it): the floor, about 0.38 m ahead, its height within the calibration's spread
    # of the beam's drop (robot.json sim.ir_curves accuracy_frac) and a centimetre of the whole-cm
    # reading and its noise
    stood = robot.wait_for("sim/truth", lambda m: m["stamp_ns"] >= 4.5e9, timeout=20)[0]
    time.sleep(max(0.0, stood + 0.5 - time.monotonic()))
    floor = [g for _, g in robot.of("sensor/ground", since=stood, until=stood + 0.5)]
    down = r["sensors"]["ir"]["down"]
    drop = down["z"] - r["legs"]["grounded_height"]
    spot = down["x"] + drop / math.tan(down["pitch"])  # where the beam meets the floor, standing
    assert len(floor) >= 5 and all(abs(g["height_m"]) < r["sim"]["ir_curves"]["GP2D120"]["accuracy_frac"] * drop + 0.01
                                   and abs(g["ahead_m"] - spot) < 0.04 for g in floor), (floor, spot)


def test_console_walk_moves_brain_walk_is_dropped_and_the_deadman_stops(robot):
    robot.put("mode_set", {"auto": False, "source": "console"})
    x0 = robot.wait_for("sim/truth")[1]["x"]
    end = time.monotonic() + 15
    while robot.of("sim/truth")[-1][1]["x"] < x0 + 0.1:  # stand-up first, then it walks
        assert time.monotonic() < end, "the robot did not move forward under console commands"
        robot.put("cmd_walk", {"x": 1.0, "y": 0.0, "rotation": 0.0, "source": "console"})
        last_cmd = time.monotonic()
        time.sleep(0.1)
    stop = STOP[robot.protocol].hex(" ").upper()
    _, frame = robot.wait_for("spi/motor/frame", lambda m: m["message"] == "walk" and m["bytes"] == stop,
                              since=last_cmd)
    t_stop = frame["stamp_ns"] * 1e-9  # the edge's clock (this host's monotonic one) when it went out
    cfg = schemas.robot()["edge"]
    poll_period = cfg["keepalive_ms"] / 1000
    assert cfg["deadman_ms"] / 1000 <= t_stop - last_cmd < (cfg["deadman_ms"] / 1000 + poll_period) + 0.05
    robot.wait_for("mode", lambda m: m["reason"].startswith("deadman"), since=last_cmd)
    time.sleep(1.0)  # the gait finishes the step it was in
    rest = [m["x"] for _, m in robot.of("sim/truth", since=time.monotonic() - 0.3)]
    assert max(rest) - min(rest) < 0.002

    stats0 = robot.wait_for("edge/stats", since=time.monotonic())[1]
    for _ in range(10):
        robot.put("cmd_walk", {"x": 1.0, "y": 0.0, "rotation": 0.0, "source": "brain"})
        time.sleep(0.1)
    time.sleep(0.5)
    after = [m["x"] for _, m in robot.of("sim/truth", since=time.monotonic() - 1.5)]
    assert max(after) - min(after) < 0.002  # manual mode: the brain cannot move it
    stats1 = robot.wait_for("edge/stats", since=time.monotonic())[1]
    assert stats1["dropped_commands"] - stats0["dropped_commands"] == 10
    assert stats1["errors"]["cmd_walk.wrong_mode"] >= 10


GAIT_FRAMES = {"2016": {True: "1B 01", False: "18 00"}, "v2": {True: "E5 1B 01 8E 6C", False: "E5 18 00 F1 28"}}


def test_the_obstacle_gait_reaches_the_motor_unit_once_per_change(robot):
    """set_obstacle_gait (ID 0x06 in either form, frames.txt obstacle_gait_*), once per change; the
    motor unit says so in its debug text and the edge reports the gait in force on `mode`."""
    t0 = time.monotonic()
    assert robot.wait_for("mode", since=t0 - 3)[1].get("obstacle_gait") is False  # the edge's start sent "off"
    for engaged in (True, False):
        since = time.monotonic()
        for _ in range(3):  # asked three times: one frame
            robot.put("cmd_obstacle_gait", {"engaged": engaged, "source": "console"})
        robot.wait_for("motor/debug", lambda m: m["text"] == f"obstacle gait {'on' if engaged else 'off'}", since=since)
        robot.wait_for("mode", lambda m: m.get("obstacle_gait") is engaged, since=since)
        time.sleep(0.2)
        sent = [m["bytes"] for _, m in robot.of("spi/motor/frame", since) if m["message"] == "set_obstacle_gait"]
        assert sent == [GAIT_FRAMES[robot.protocol][engaged]], sent
