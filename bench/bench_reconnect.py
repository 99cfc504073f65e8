"""How long a laptop client takes to resume after the robot's router is back (issue 26).

A deployment of `hexwire keys` in a temporary folder; the robot is a bare router process with its
robot.json5 publishing sensor/ranges at 50 Hz; the laptop is a client session with an operator's
config, opened the hexwire way (hexwire/zsession.py). Between them a small TCP relay that can stall
(holds every byte, keeps the connections: a WiFi link gone quiet) or reset (closes every connection
and refuses new ones: a link or a router that went away). Per fault, the time from the link (or the
router) being back to the client's next sample, over a few tries, and the median.

    .venv/bin/python bench/bench_reconnect.py [--tries 3]

Each try of the stall lasts past zenoh's lease (keys/zconfigs.py LEASE_MS), so the client's
transport is closed and opened again; a try takes about 10-15 s."""

from __future__ import annotations

import argparse
import select
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from hexwire.keys import zconfigs
from hexwire.keys.store import Deployment
from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared

ROUTER = r"""
import itertools, sys, time
from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared
session = open_prepared(prepare(sys.argv[1]))
print("up", flush=True)
for seq in itertools.count():
    session.put("hex/hex1/sensor/ranges", b'{"seq": %d}' % seq)
    time.sleep(0.02)
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Relay:
    """127.0.0.1:port -> 127.0.0.1:upstream, with stall() / resume() and refuse() / accept()."""

    def __init__(self, port: int, upstream: int):
        self.port, self.upstream = port, upstream
        self.stalled = threading.Event()
        self.conns: list[socket.socket] = []
        self.lock = threading.Lock()
        self.listener: socket.socket | None = None
        self.accept()

    def accept(self) -> None:
        ls = socket.socket()
        ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        ls.bind(("127.0.0.1", self.port))
        ls.listen(16)
        self.listener = ls
        threading.Thread(target=self._serve, args=(ls,), daemon=True).start()

    def refuse(self) -> None:
        """Every connection reset, the port closed (connections refused) until accept()."""
        ls, self.listener = self.listener, None
        ls.shutdown(socket.SHUT_RDWR)  # wakes the accept() (a plain close would leave it listening)
        ls.close()
        with self.lock:
            for c in self.conns:
                try:  # linger 0: the close sends a reset
                    c.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
                except OSError:
                    pass  # closed by its pump already
                c.close()
            self.conns.clear()

    def _serve(self, ls: socket.socket) -> None:
        while True:
            try:
                down, _ = ls.accept()
            except OSError:
                return
            try:
                up = socket.create_connection(("127.0.0.1", self.upstream))
            except OSError:
                down.close()
                continue
            with self.lock:
                self.conns += [down, up]
            threading.Thread(target=self._pump, args=(down, up), daemon=True).start()

    def _pump(self, a: socket.socket, b: socket.socket) -> None:
        peer = {a: b, b: a}
        try:
            while True:
                if self.stalled.is_set():
                    time.sleep(0.01)
                    continue
                ready, _, _ = select.select([a, b], [], [], 0.05)
                for s in ready:
                    data = s.recv(65536)
                    if not data:
                        raise OSError("closed")
                    peer[s].sendall(data)
        except (OSError, ValueError):
            for s in (a, b):
                s.close()


def wait_sample(got: list, after: float, timeout: float = 30.0) -> float:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if got and got[-1] > after:
            return next(t for t in got if t > after) - after
        time.sleep(0.005)
    raise RuntimeError(f"no sample within {timeout} s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tries", type=int, default=3)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-reconnect-"))
    router_port, relay_port = free_port(), free_port()
    d = Deployment(tmp / "keys")
    d.init("hex1", f"tls/127.0.0.1:{router_port}")
    d.issue("op", "operator", connect=f"tls/127.0.0.1:{relay_port}")

    def start_router():
        """The router process, and when its port first took a connection (its listener bound)."""
        p = subprocess.Popen([sys.executable, "-c", ROUTER, str(d.dir / "robot.json5")], stdout=subprocess.PIPE, text=True)
        while True:
            try:
                socket.create_connection(("127.0.0.1", router_port), timeout=1).close()
                listening = time.monotonic()
                break
            except OSError:
                assert p.poll() is None
                time.sleep(0.002)
        assert p.stdout.readline().startswith("up")
        return p, listening

    relay = Relay(relay_port, router_port)
    router, _ = start_router()
    got: list[float] = []
    session = open_prepared(prepare(d.dir / "op.json5"), wait=True, who="bench")
    sub = session.declare_subscriber("hex/hex1/sensor/ranges", lambda s: got.append(time.monotonic()))
    results: dict[str, list[float]] = {}
    lease_s = zconfigs.LEASE_MS / 1000
    try:
        wait_sample(got, time.monotonic())
        for k in range(args.tries):
            for down_s in (1.0, 8.0):
                name = f"router restarted, {down_s:g} s down"
                router.terminate()
                router.wait(10)
                time.sleep(down_s)
                router, up = start_router()
                results.setdefault(name, []).append(wait_sample(got, up))
            name = "link reset, 8 s refused"
            relay.refuse()
            time.sleep(8.0)
            relay.accept()
            results.setdefault(name, []).append(wait_sample(got, time.monotonic()))
            name = f"link stalled {lease_s + 3:g} s (past the {lease_s:g} s lease)"
            relay.stalled.set()
            time.sleep(lease_s + 3)
            relay.stalled.clear()
            back = time.monotonic()
            results.setdefault(name, []).append(wait_sample(got, back))
            time.sleep(1.0)
    finally:
        sub.undeclare()
        session.close()
        router.terminate()
        router.wait(10)
    print(f"client resumes (s from the router or link back to the next sample), {args.tries} tries each; "
          f"lease {zconfigs.LEASE_MS} ms, retry {zconfigs.RETRY_MS}, open_timeout {zconfigs.OPEN_TIMEOUT_MS} ms")
    width = max(map(len, results))
    for name, times in results.items():
        print(f"  {name:<{width}}  median {statistics.median(times):.2f}  max {max(times):.2f}  "
              f"({', '.join(f'{t:.2f}' for t in times)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
