"""The virtual SPI bus on Unix sockets: a scripted 2016-style client walks the robot down the
corridor, turns it on the spot and reads sensor frames; bad requests get clear errors."""

import math
import socket
import time

import pytest

from hexwire.sim import Simulator
from hexwire.sim.spi_server import SpiServer
from sim_helpers import HZ, MAZES, Master2016, SocketClient, need_host_libs, serve_in_background

# simulated seconds per real second: quick, within what one core sustains, and slow enough that
# the client's gaps between transfers stay well under the slaves' 20 ms stale time
RATE = 5.0


@pytest.fixture
def served(tmp_path):
    need_host_libs()
    sim = Simulator(MAZES / "corridor.maze", seed=1)
    logged = []  # what the server logs, but for its notices of running behind a busy CPU

    def log(msg):
        if "behind real time" not in msg:
            logged.append(msg)
    server = SpiServer(sim, tmp_path / "spi", rate=RATE, log=log)
    finish = serve_in_background(server)
    yield sim, server, tmp_path / "spi", logged
    finish()


def wait_sim(sim, until_s, timeout=60):
    end = time.monotonic() + timeout
    while sim.time_s < until_s:
        assert time.monotonic() < end, f"the simulator is stuck at {sim.time_s:.2f} s"
        time.sleep(0.005)


def test_scripted_2016_client_walks_turns_and_reads_sensors(served):
    sim, server, spi_dir, logged = served
    client = SocketClient(spi_dir)
    m = Master2016(client.xfer)
    wait_sim(sim, 4.0)  # boot and stand up

    frame = m.ask("sensor", 0x24)
    ir = {s.name: s for s in sim.ir}
    for name in ("fl", "bl", "fr", "br"):
        s = ir[name]
        assert frame[f"ir_{name}"] == pytest.approx(s.distance_m, abs=s.distance_m * s.curve.accuracy + 0.01), name
    assert frame["lidar"] == pytest.approx(0.01)  # looking out of the open exit: no return

    start = sim.truth()
    t_end = sim.time_s + 6.0
    while sim.time_s < t_end:  # 2016 auto GO_FORWARD: garbage byte, walk frame, read ACK
        client.xfer("motor", b"\x00")
        client.xfer("motor", bytes.fromhex("87 04 FF 7F 81 01"))
        assert client.xfer("motor", b"\x00") == b"\x0f"
        time.sleep(0.02)
    walked = sim.truth()
    assert walked["x"] - start["x"] > 0.3 and abs(walked["y"] - start["y"]) < 0.1

    # 2016 TURN_LEFT: walk 00 00 7F 7F B3 01 (rotation 0.40 in auto mode)
    client.xfer("motor", b"\x00")
    client.xfer("motor", bytes.fromhex("87 04 7F 7F B3 01"))
    assert client.xfer("motor", b"\x00") == b"\x0f"
    seen_busy = False
    deadline = sim.time_s + 15.0
    while sim.time_s < deadline:
        busy = m.ask("motor", 0x03)["busy"]
        seen_busy |= busy
        if seen_busy and not busy:
            break
        time.sleep(0.02)
    turned = sim.truth()
    assert seen_busy
    assert math.remainder(turned["heading"] - walked["heading"], 2 * math.pi) == pytest.approx(0.4 * math.pi, abs=0.2)
    assert math.hypot(turned["x"] - walked["x"], turned["y"] - walked["y"]) < 0.12
    assert logged == [] and server.transfers > 20
    client.close()


def raw(spi_dir, name="spi0.0.sock"):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(10)
    s.connect(str(spi_dir / name))
    return s


def closed_by_server(s) -> bool:
    try:
        return s.recv(16) == b""
    except ConnectionResetError:
        return True


@pytest.mark.parametrize("name, request_bytes, words", [
    ("spi0.0.sock", HZ.to_bytes(4, "big") + (0).to_bytes(2, "big"), "length 0 (a transfer carries 1..4096 bytes)"),
    ("spi0.0.sock", HZ.to_bytes(4, "big") + (5000).to_bytes(2, "big") + bytes(10), "length 5000"),
    ("spi1.0.sock", (0).to_bytes(4, "big") + (1).to_bytes(2, "big") + b"\x00", "clock rate 0 Hz"),
    ("spi1.0.sock", (8_000_000).to_bytes(4, "big") + (1).to_bytes(2, "big") + b"\x00", "above the sensor unit's SPI cap"),
])
def test_bad_requests_are_refused_with_the_reason(served, name, request_bytes, words):
    sim, server, spi_dir, logged = served
    s = raw(spi_dir, name)
    s.sendall(request_bytes)
    assert closed_by_server(s)
    s.close()
    assert len(logged) == 1 and words in logged[0] and logged[0].startswith(name)
    # the bus still serves everybody else
    client = SocketClient(spi_dir)
    assert len(client.xfer("sensor", bytes(3))) == 3
    client.close()


@pytest.mark.parametrize("sent, words", [
    (HZ.to_bytes(4, "big") + (10).to_bytes(2, "big") + bytes(3), "short read: the connection closed after 3 of 10 MOSI bytes"),
    (HZ.to_bytes(4, "big")[:3], "short read: the connection closed 3 bytes into a 6-byte request header"),
])
def test_short_reads_are_reported(served, sent, words):
    sim, server, spi_dir, logged = served
    s = raw(spi_dir)
    s.sendall(sent)
    s.shutdown(socket.SHUT_WR)
    time.sleep(0.05)
    s.close()
    end = time.monotonic() + 5
    while not logged and time.monotonic() < end:
        time.sleep(0.01)
    assert logged and words in logged[0]


def test_a_transfer_takes_its_bus_time(served):
    sim, server, spi_dir, logged = served
    client = SocketClient(spi_dir, hz=HZ)
    n = 200  # 64 ms of simulated time at 25 kHz, 8 ms of real time at RATE
    t0 = time.monotonic()
    assert len(client.xfer("sensor", bytes(n))) == n
    assert time.monotonic() - t0 >= n * 8 / HZ / RATE * 0.9
    client.close()


def test_a_simulator_that_falls_behind_its_pace_says_so(tmp_path):
    """at 1000x real time the simulator cannot keep up: it says how far behind it is, once per 5 s"""
    said = []
    server = SpiServer(Simulator(MAZES / "corridor.maze"), tmp_path, rate=1000.0, log=said.append)
    try:
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            server.step()
    finally:
        server.close()
    behind = [m for m in said if "behind real time x 1000" in m]
    assert len(behind) == 1 and "the CPU cannot keep up" in behind[0], said
    assert server.behind_s > 0.5
