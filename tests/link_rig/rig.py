"""The link rig: a secure deployment (`hexwire keys`) with the robot side (the simulator, the edge
as the TLS router, a recorder) and the laptop side (the brain, a console) on two hosts
(netns.py), and toxiproxy between them (toxiproxy.py, faults.py): every byte between the laptop
side and the edge's router crosses the proxy. The rig's own session (`observer()`) is on the
robot side, a client of the router straight across the robot's veth pair, not through the proxy:
what it sees is what the robot sees.

    with Rig(workdir, Topology.make(), latency_ms=40, jitter_ms=25) as rig:
        rig.start_robot(maze_file, seed=1)
        rig.start_brain()
        session = rig.observer()
        rig.link.begin(FAULTS["stall3"]); ...; rig.link.end()
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import zenoh

from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared

from . import children
from .faults import Link
from .netns import Topology
from .toxiproxy import Server

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
ROUTER_PORT = 7447  # in the robot's namespace, where nothing else listens
ROBOT_SIDE = {"simulator": "sim", "recorder": "operator", "rig": "operator"}
LAPTOP_SIDE = {"brain": "brain", "console": "operator"}


class RigError(RuntimeError):
    pass


def free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def keys(*args) -> None:
    r = subprocess.run(HEXWIRE + ["keys", *map(str, args)], capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        raise RigError(f"hexwire keys {' '.join(map(str, args))}: {r.stderr.strip()}")


class Rig:
    def __init__(self, workdir: Path, topology: Topology, latency_ms: int = 0, jitter_ms: int = 0,
                 robot: str = "hex1"):
        self.dir = Path(workdir)
        self.net = topology
        self.robot = robot
        self.procs: dict[str, subprocess.Popen] = {}
        self.sessions: list[zenoh.Session] = []
        self.logs = self.dir / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1",
                    "HEXWIRE_ZENOH_PORT": str(free_port("127.0.0.1"))}  # no process strays onto a running hub
        self.router_port = ROUTER_PORT if topology.isolated else free_port("127.0.0.1")
        self.router = f"{topology.robot_addr}:{self.router_port}"
        self.proxy_port = free_port(topology.proxy_addr)
        self.proxy_endpoint = f"{topology.proxy_addr}:{self.proxy_port}"
        self.keys = self.dir / "keys"
        self._make_keys()
        self.toxiproxy = Server("127.0.0.1", free_port("127.0.0.1"), self.logs / "toxiproxy.log")
        try:
            # upstream: this host's way to the router, across the robot's veth pair
            self.proxy = self.toxiproxy.api.create("laptop-robot", self.proxy_endpoint, self.router)
            self.link = Link(self.proxy, latency_ms, jitter_ms)
        except BaseException:
            self.toxiproxy.close()
            raise

    def _make_keys(self) -> None:
        hosts = dict.fromkeys([self.net.robot_addr, self.net.proxy_addr])
        keys("init", self.keys, "--robot", self.robot, "--listen", f"tls/{self.router}",
             *[a for h in hosts for a in ("--host", h)])
        for name, role in ROBOT_SIDE.items():
            keys("issue", self.keys, name, "--role", role, "--connect", f"tls/{self.router}")
        for name, role in LAPTOP_SIDE.items():
            keys("issue", self.keys, name, "--role", role, "--connect", f"tls/{self.proxy_endpoint}")

    def config(self, name: str) -> Path:
        return self.keys / f"{name}.json5"

    # ---- processes ----------------------------------------------------------------------------
    def spawn(self, name: str, side: str, argv: list[str]) -> subprocess.Popen:
        p = children.start(self.net.prefix(side) + argv, self.logs / f"{name}.log", self.env)
        self.procs[name] = p
        return p

    def start_robot(self, maze: Path, seed: int = 0, truth_hz: int = 50, record: bool = True,
                    timeout_s: float = 40.0) -> None:
        """The simulator, then the edge (it needs the simulator's SPI bus), then a recorder of
        hex/<r>/** into workdir/recording/; returns once the router takes a client."""
        spi = self.dir / "spi"
        spi.mkdir(exist_ok=True)
        self.summary = self.dir / "sim-summary.json"
        self.spawn("sim", "robot", HEXWIRE + ["sim", "--maze", str(maze), "--seed", str(seed), "--spi-dir", str(spi),
                                              "--truth-hz", str(truth_hz), "--summary", str(self.summary),
                                              "--zenoh-config", str(self.config("simulator"))])
        self._wait(lambda: (spi / "spi1.0.sock").exists(), timeout_s, "the simulator's SPI bus", "sim")
        self.spawn("edge", "robot", HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", str(spi), "--no-button",
                                               "--robot", self.robot, "--node-id", "robot",
                                               "--zenoh-config", str(self.keys / "robot.json5")])
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.observer()
                break
            except zenoh.ZError:
                self._alive("edge", "sim")
                if time.monotonic() > deadline:
                    raise RigError(f"the edge's router took no client within {timeout_s} s: "
                                   f"{children.tail(self.procs['edge'])}") from None
                time.sleep(0.2)
        if record:
            self.recording = self.dir / "recording"
            self.recording.mkdir(exist_ok=True)
            self.spawn("recorder", "robot", HEXWIRE + ["record", "--robot", self.robot, "--keys", f"hex/{self.robot}/**",
                                                       "--out", f"{self.recording}/", "--status",
                                                       str(self.dir / "recorder-status.json"),
                                                       "--zenoh-config", str(self.config("recorder"))])

    def start_brain(self, extra: list[str] | None = None) -> subprocess.Popen:
        return self.spawn("brain", "laptop", HEXWIRE + ["brain", "--robot", self.robot, "--node-id", "laptop",
                                                        "--zenoh-config", str(self.config("brain")), *(extra or [])])

    def start_console(self, port: int = 8470) -> subprocess.Popen:
        return self.spawn("console", "laptop", HEXWIRE + ["console", "--robot", self.robot, "--port", str(port),
                                                          "--zenoh-config", str(self.config("console"))])

    def observer(self) -> zenoh.Session:
        """A robot-side client session of the router (operator rights: it may put mode/set)."""
        if self.sessions:
            return self.sessions[0]
        session = open_prepared(prepare(self.config("rig")))
        self.sessions.append(session)
        return session

    def exited(self) -> dict[str, int]:
        """name -> exit code of every rig process that has ended."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def _alive(self, *names: str) -> None:
        for n in names:
            p = self.procs[n]
            if p.poll() is not None:
                raise RigError(f"{n} exited with {p.returncode}: {children.tail(p)}")

    def _wait(self, cond, timeout_s: float, what: str, *watch: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not cond():
            self._alive(*watch)
            if time.monotonic() > deadline:
                raise RigError(f"no {what} within {timeout_s} s")
            time.sleep(0.05)

    # ---- teardown -----------------------------------------------------------------------------
    def close(self) -> None:
        for s in self.sessions:
            try:
                s.close()
            except Exception:  # a session of a router already gone
                pass
        self.sessions.clear()
        # the laptop side first, then the recorder (it finishes its file), the edge, the simulator
        for name in ("console", "brain", "recorder", "edge", "sim"):
            if name in self.procs:
                children.stop(self.procs[name])
        for p in self.procs.values():
            children.stop(p)
        self.toxiproxy.close()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
