"""`hexwire edge` / `hexwire button` on the command line, the socket bus client, and deploy/."""

import configparser
import shlex
import socket
import struct
import threading
import time
from pathlib import Path

import pytest
import zenoh

from hexwire.cli import main
from hexwire.edge.buses import BusError, SocketBus, open_buses, socket_path
from hexwire.edge.clock import ManualClock
from hexwire.edge.scripted import FakeSensorUnit, ScriptedBus, ScriptedSlave

ROOT = Path(__file__).resolve().parents[1]


def test_spidev_without_the_module_names_it(capsys, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "spidev", None)  # as on any machine but the Pi
    assert main(["edge", "--bus", "spidev", "--duration", "0.1"]) == 2
    assert "needs the Python module 'spidev', which is not installed" in capsys.readouterr().err


def test_spidev_without_the_device_names_it(capsys, monkeypatch):
    import types
    monkeypatch.setitem(__import__("sys").modules, "spidev", types.ModuleType("spidev"))
    if Path("/dev/spidev0.0").exists():
        pytest.fail("this machine has /dev/spidev0.0: the test needs one without it")
    assert main(["edge", "--bus", "spidev"]) == 2
    assert "SPI device /dev/spidev0.0 does not exist" in capsys.readouterr().err


def test_sim_bus_defaults_to_the_simulators_spi_dir(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # tempfile.gettempdir() is cached: clear it
    monkeypatch.setattr("tempfile.tempdir", None)
    assert main(["edge", "--bus", "sim"]) == 2
    assert f"no simulator SPI bus at {tmp_path}/hexwire-sim/spi0.0.sock" in capsys.readouterr().err


def test_sim_bus_without_a_simulator_names_the_socket(tmp_path, capsys):
    assert main(["edge", "--bus", "sim", "--spi-dir", str(tmp_path)]) == 2
    assert f"no simulator SPI bus at {tmp_path}/spi0.0.sock" in capsys.readouterr().err


@pytest.mark.parametrize("args,message", [
    (["--robot", "Hex_1"], "robot id 'Hex_1'"),
    (["--deadman-ms", "0"], "deadman_ms 0: must be positive"),
    (["--deadman-ms", "100"], "keepalive_ms 200: must be positive and shorter than deadman_ms 100"),
    (["--spi-hz", "10"], "spi_hz 10"),
    (["--spi-hz", "30001"], "spi_hz 30001: above the sensor unit's SPI cap of 30000 Hz, the highest clock at which "
                            "its SPI interrupt loads the next byte within half an SCK period (robot.json spi.max_hz"),
    (["--sensor-hz", "-1"], "sensor_hz -1.0: a rate cannot be negative"),
])
def test_bad_settings_are_refused_by_name(args, message, capsys):
    assert main(["edge", "--bus", "sim", "--spi-dir", "/nonexistent"] + args) == 2
    assert message in capsys.readouterr().err


def test_spi_hz_at_the_cap_is_taken(tmp_path, capsys):
    """25000 Hz passes the settings and the edge goes on to its bus (none here)."""
    assert main(["edge", "--bus", "sim", "--spi-dir", str(tmp_path), "--spi-hz", "25000"]) == 2
    err = capsys.readouterr().err
    assert f"no simulator SPI bus at {tmp_path}/spi0.0.sock" in err and "SPI cap" not in err


def test_spi_cap_names_the_unit_it_comes_from(monkeypatch):
    from hexwire import schemas
    from hexwire.edge.config import EdgeConfig, spi_caps

    assert spi_caps() == {"sensor": 30000, "motor": 30000}
    assert EdgeConfig.defaults(spi_hz=30000).spi_hz == 30000
    real = schemas.robot()
    monkeypatch.setattr(schemas, "robot", lambda: dict(real, spi={"max_hz": {"sensor": 25000, "motor": 20000}}))
    with pytest.raises(ValueError, match="spi_hz 25000: above the motor unit's SPI cap of 20000 Hz"):
        EdgeConfig.defaults()
    assert EdgeConfig.defaults(spi_hz=20000).spi_hz == 20000


class OneSlaveServer:
    """The DESIGN.md socket protocol served over the scripted slave, for the client's sake."""

    def __init__(self, path, answer_short=False):
        self.listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.listener.bind(str(path))
        self.listener.listen(1)
        self.bus = ScriptedBus(ScriptedSlave(FakeSensorUnit()), 25_000, ManualClock())
        self.requests = []
        self.answer_short = answer_short
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        conn, _ = self.listener.accept()
        with conn:
            while True:
                head = conn.recv(6, socket.MSG_WAITALL)
                if len(head) < 6:
                    return
                hz, n = struct.unpack(">IH", head)
                mosi = conn.recv(n, socket.MSG_WAITALL)
                self.requests.append((hz, mosi))
                miso = self.bus.xfer(mosi)
                conn.sendall(miso[:-1] if self.answer_short else miso)
                if self.answer_short:
                    return


def test_socket_bus_speaks_the_design_protocol(tmp_path):
    server = OneSlaveServer(tmp_path / "spi1.0.sock")
    bus = SocketBus(tmp_path / "spi1.0.sock", 25_000)
    miso = bus.xfer(bytes.fromhex("00 09 24") + bytes(10))
    assert server.requests == [(25_000, bytes.fromhex("00 09 24") + bytes(10))]
    assert miso[3] == 0x0F and miso[4:13] == bytes.fromhex("90 07 0C 21 23 29 FF 01 81")
    with pytest.raises(ValueError, match="1..4096 bytes, not 0"):
        bus.xfer(b"")
    bus.close()


def test_socket_bus_short_answer_is_a_bus_error(tmp_path):
    OneSlaveServer(tmp_path / "spi0.0.sock", answer_short=True)
    bus = SocketBus(tmp_path / "spi0.0.sock", 25_000, timeout_s=2)
    with pytest.raises(BusError, match="closed the connection after 2 of 3 bytes"):
        bus.xfer(bytes(3))


def test_socket_bus_silent_simulator_is_a_bus_error_after_the_timeout(tmp_path):
    path = tmp_path / "spi0.0.sock"
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(str(path))
    srv.listen(1)
    bus = SocketBus(path, 25_000, timeout_s=0.3)
    start = time.monotonic()
    with pytest.raises(BusError, match="did not answer within 0.3 s"):
        bus.xfer(bytes(3))
    assert 0.25 < time.monotonic() - start < 2
    srv.close()


def test_socket_paths_follow_the_2016_wiring(tmp_path):
    assert socket_path(tmp_path, "motor") == tmp_path / "spi0.0.sock"
    assert socket_path(tmp_path, "sensor") == tmp_path / "spi1.0.sock"
    with pytest.raises(BusError, match="unknown bus 'usb'"):
        open_buses("usb", 25_000)


def test_systemd_unit_runs_a_command_line_the_edge_accepts():
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.read(ROOT / "deploy" / "hexwire-edge.service")
    argv = shlex.split(unit["Service"]["ExecStart"])
    assert argv[0].endswith("/hexwire") and argv[1] == "edge"
    import argparse
    from hexwire.edge import cli
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(argv[1:])
    assert args.bus == "spidev" and args.zenoh_config == "/etc/hexwire/robot.json5"  # of `hexwire keys init`
    assert unit["Service"]["Restart"] == "always"
    assert "spi" in unit["Service"]["SupplementaryGroups"].split()


def test_the_robot_config_of_hexwire_keys_is_a_tls_router_with_access_control(tmp_path):
    """deploy/ ships no zenoh config: `hexwire keys init` makes the one the unit points at."""
    import json
    from hexwire.keys.store import Deployment
    from hexwire.tlsconfig import prepare
    assert not list((ROOT / "deploy").glob("*.json5"))
    d = Deployment(tmp_path / "k")
    d.init("hex1")
    conf = prepare(d.dir / "robot.json5").config
    assert json.loads(conf.get_json("mode")) == "router"
    assert json.loads(conf.get_json("listen/endpoints")) == ["tls/0.0.0.0:7447"]
    assert json.loads(conf.get_json("transport/link/tls/enable_mtls")) is True
    assert json.loads(conf.get_json("transport/link/protocols")) == ["tls"]
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
