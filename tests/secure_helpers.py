"""A secure deployment on loopback TLS for tests: `hexwire keys` in a temporary folder, the simulator
and the edge (the TLS router) as processes, client sessions of each role, a process's stderr read
as it comes. The edge may run with its clock at a given date (libfaketime, Debian `faketime`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from hexwire import schemas
from hexwire.maze import MAZES_DIR
from hexwire.tlsconfig import Prepared, prepare
from hexwire.zsession import open_prepared

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
REPO = Path(__file__).resolve().parents[1]
LIBS = REPO / "build" / "host"
LIBFAKETIME = Path("/usr/lib/x86_64-linux-gnu/faketime/libfaketime.so.1")


def keys(*args) -> subprocess.CompletedProcess:
    return subprocess.run(HEXWIRE + ["keys", *map(str, args)], capture_output=True, text=True, timeout=30)


def clock_at(date: str) -> dict[str, str]:
    """The environment of a process whose wall clock starts at `date` ("1970-01-01 00:00:30") and runs
    on, as a Pi's without a real-time clock does before NTP. libfaketime shifts its monotonic clock
    alike (harmless: only differences of it count); left alone (FAKETIME_DONT_FAKE_MONOTONIC), its
    time.sleep never returns (libfaketime 0.9.10 and clock_nanosleep's absolute deadlines)."""
    if not LIBFAKETIME.exists():
        raise AssertionError(f"{LIBFAKETIME} is missing: `make setup` installs Debian's faketime")
    return {**os.environ, "LD_PRELOAD": str(LIBFAKETIME), "FAKETIME": f"@{date}"}


class Client:
    """A client session of one role, recording every hex/hex1/** sample."""

    def __init__(self, conf: zenoh.Config | Prepared):
        # a prepared config as hexwire opens it: the certificate's first free zenoh id
        self.session = open_prepared(conf) if isinstance(conf, Prepared) else zenoh.open(conf)
        self.samples, self.marks = [], []
        self.sub = self.session.declare_subscriber("hex/hex1/**", self._on)

    def _on(self, s):
        self.samples.append((time.monotonic(), str(s.key_expr), s.payload.to_bytes()))
        self.marks.append((time.monotonic(), str(s.key_expr), int(s.priority)))

    def of(self, suffix, since=0.0):
        return [json.loads(p) for t, k, p in list(self.samples) if k == f"hex/hex1/{suffix}" and t >= since]

    def wait_for(self, suffix, pred=lambda m: True, timeout=10.0, since=0.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for m in self.of(suffix, since):
                if pred(m):
                    return m
            time.sleep(0.02)
        raise AssertionError(f"no {suffix} sample matching within {timeout} s")

    def put(self, name, body, seq=0):
        self.session.put(schemas.key(name, "hex1"),
                         schemas.canonical_json({"stamp_ns": time.monotonic_ns(), "seq": seq, **body}))

    def close(self):
        self.session.close()


class Lines:
    """A process's stderr, read line by line as it comes, with the time each line came."""

    def __init__(self, stream):
        self.lines: list[tuple[float, str]] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream):
        for line in stream:
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    def text(self) -> str:
        return "\n".join(line for _, line in list(self.lines))

    def wait_for(self, part: str, timeout: float = 20.0, proc=None, after: float = 0.0) -> float:
        """The time the first line with `part` came (after `after`); fails at the timeout or when
        `proc` has ended without it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if part in line and t >= after:
                    return t
            if proc is not None and proc.poll() is not None:
                self._thread.join(2)
                for t, line in list(self.lines):
                    if part in line and t >= after:
                        return t
                break
            time.sleep(0.05)
        raise AssertionError(f"no line with {part!r} within {timeout} s:\n{self.text()}")


def start_robot(d: Path, spi: Path, edge_env: dict | None = None, duration: float = 90):
    """The simulator (its sim certificate) and the edge on its bus with DIR/robot.json5, as
    processes; returns them and an operator Client once the edge's router takes it. The simulator
    starts first: it serves the SPI bus the edge needs, and its client waits for the edge's router."""
    if not (LIBS / "libsensor.so").exists():
        raise AssertionError("the firmware host libraries are missing: run `make host-libs` first")
    sim = subprocess.Popen(HEXWIRE + ["sim", "--maze", str(MAZES_DIR / "l-turn.maze"), "--spi-dir", str(spi),
                                      "--duration", str(duration), "--zenoh-config", str(d / "simulator.json5")],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 20
    while not (spi / "spi1.0.sock").exists():
        assert time.monotonic() < deadline and sim.poll() is None, sim.stderr.read()
        time.sleep(0.05)
    edge = subprocess.Popen(HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", str(spi), "--no-button", "--node-id", "tls",
                                       "--zenoh-config", str(d / "robot.json5")], stderr=subprocess.PIPE, text=True,
                            env=edge_env)
    deadline = time.monotonic() + 20
    while True:  # until the edge's router listens (each try waits up to the config's connect timeout)
        try:
            return sim, edge, Client(prepare(d / "op.json5"))
        except (zenoh.ZError, TimeoutError):
            if time.monotonic() > deadline or edge.poll() is not None:
                stop(sim, edge)
                raise AssertionError(edge.stderr.read()) from None
            time.sleep(0.2)


def stop(*procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        p.wait(10)
