"""The link rig (tests/link_rig/, issue 26) is real: two network namespaces joined to this host by
veth pairs, toxiproxy (built by `make setup`) between them, and what its faults do to TCP as the
laptop side sees it, measured through sockets made inside the namespaces: the latency toxic adds
at least its latency to each round trip, a stall holds every byte and loses none, a reset closes
the connection and refuses new ones; then the secure deployment across it, the brain in the
laptop's namespace reaching the edge's router in the robot's only through the proxy.

Where namespaces cannot be made (not root, no iproute2, no CAP_NET_ADMIN) the tests fail and say
why: the rig is what bench/bench_link.py measures with."""

from __future__ import annotations

import json
import os
import select
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest
import zenoh

from hexwire.maze import MAZES_DIR
from link_rig.faults import FAULTS, Fault, Link
from link_rig.netns import NetnsError, Topology
from link_rig.rig import Rig
from link_rig.toxiproxy import Server

ECHO_PORT = 7600


@pytest.fixture(scope="module")
def net():
    try:
        topology = Topology.make()
    except NetnsError as exc:
        pytest.fail(f"the link rig needs two network namespaces on this machine and cannot make them: {exc}")
    yield topology
    topology.close()


class Echo:
    """A TCP echo server inside the robot's namespace (its socket made there), counting bytes."""

    def __init__(self, net: Topology):
        self.sock = net.socket("robot")
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((net.robot_addr, ECHO_PORT))
        self.sock.listen()
        self.received = 0
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            threading.Thread(target=self._echo, args=(conn,), daemon=True).start()

    def _echo(self, conn):
        with conn:
            while True:
                try:
                    data = conn.recv(65536)
                except OSError:
                    return
                if not data:
                    return
                self.received += len(data)
                try:
                    conn.sendall(data)
                except OSError:
                    return


@pytest.fixture(scope="module")
def link(net, tmp_path_factory):
    echo = Echo(net)
    server = Server("127.0.0.1", _free_port(), tmp_path_factory.mktemp("toxiproxy") / "toxiproxy.log")
    port = _free_port(net.proxy_addr)
    proxy = server.api.create("echo", f"{net.proxy_addr}:{port}", f"{net.robot_addr}:{ECHO_PORT}")
    yield Link(proxy), (net.proxy_addr, port), echo
    server.close()
    echo.sock.close()


def _free_port(host="127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def laptop_connect(net, addr) -> socket.socket:
    s = net.socket("laptop")
    s.settimeout(10)
    s.connect(addr)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def round_trip(s: socket.socket) -> float:
    t0 = time.monotonic()
    s.sendall(b"p")
    assert s.recv(1) == b"p"
    return time.monotonic() - t0


def recv_exactly(s: socket.socket, n: int, timeout: float) -> bytes:
    got, end = b"", time.monotonic() + timeout
    while len(got) < n:
        left = end - time.monotonic()
        assert left > 0, f"{len(got)} of {n} bytes came back within {timeout} s"
        s.settimeout(left)
        chunk = s.recv(n - len(got))
        assert chunk, f"the connection closed after {len(got)} of {n} bytes"
        got += chunk
    return got


def counter(dev: str, name: str) -> int:
    return int(Path(f"/sys/class/net/{dev}/statistics/{name}").read_text())


def test_two_namespaces_joined_by_veth_pairs_and_traffic_crosses_them(net, link):
    _, proxy_addr, echo = link
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
    for side in ("robot", "laptop"):
        assert net.namespaces[side] in listed
        inside = subprocess.run(["ip", "-n", net.namespaces[side], "-d", "-j", "addr", "show", "veth0"],
                                capture_output=True, text=True, check=True)
        dev = json.loads(inside.stdout)[0]
        assert dev["linkinfo"]["info_kind"] == "veth" and dev["operstate"] == "UP"
        addr = net.robot_addr if side == "robot" else net.laptop_addr
        assert addr in [a["local"] for a in dev["addr_info"]]
        host = json.loads(subprocess.run(["ip", "-d", "-j", "link", "show", net.veths[side]], capture_output=True,
                                         text=True, check=True).stdout)[0]
        assert host["linkinfo"]["info_kind"] == "veth"
    # the laptop side has no way to the robot but the proxy
    direct = net.socket("laptop")
    with pytest.raises(OSError, match="unreachable"):
        direct.connect((net.robot_addr, ECHO_PORT))
    direct.close()
    before = {side: counter(net.veths[side], "rx_bytes") for side in ("robot", "laptop")}
    before_echo = echo.received
    s = laptop_connect(net, proxy_addr)
    payload = os.urandom(300_000)
    s.sendall(payload)
    assert recv_exactly(s, len(payload), 10) == payload
    s.close()
    assert echo.received - before_echo == len(payload)  # the robot's namespace took it all
    # the host's end of each pair saw it: from the laptop (sent) and from the robot (echoed)
    for side in ("robot", "laptop"):
        assert counter(net.veths[side], "rx_bytes") - before[side] >= len(payload), side


def test_the_latency_toxic_adds_at_least_its_latency_to_each_round_trip(net, link):
    lnk, proxy_addr, _ = link
    s = laptop_connect(net, proxy_addr)
    try:
        plain = sorted(round_trip(s) for _ in range(5))
        lnk.set_profile(60, 20)
        slow = sorted(round_trip(s) for _ in range(12))
    finally:
        lnk.set_profile(0, 0)
        s.close()
    assert slow[0] >= 2 * (60 - 20) / 1000, slow  # each way at least latency - jitter
    assert slow[len(slow) // 2] >= 0.1 and slow[len(slow) // 2] > plain[len(plain) // 2] + 0.08, (plain, slow)


def test_a_stall_delays_every_byte_and_loses_none(net, link):
    lnk, proxy_addr, echo = link
    s = laptop_connect(net, proxy_addr)
    round_trip(s)
    payload = os.urandom(200_000)
    before = echo.received
    stall = Fault("stall2", "stall", 2.0)
    lnk.begin(stall)
    try:
        t0 = time.monotonic()
        s.sendall(payload)
        ready, _, _ = select.select([s], [], [], 1.5)
        assert not ready, "bytes came back during the stall"
        assert echo.received == before, "the robot side got bytes during the stall"
    finally:
        lnk.end()
    assert recv_exactly(s, len(payload), 10) == payload  # all of it, in order, on the same connection
    assert time.monotonic() - t0 >= 1.5
    assert round_trip(s) < 1.0
    s.close()


def test_a_reset_closes_the_connection_and_refuses_new_ones_until_it_ends(net, link):
    lnk, proxy_addr, _ = link
    s = laptop_connect(net, proxy_addr)
    round_trip(s)
    lnk.begin(FAULTS["reset8"])
    try:
        s.settimeout(5)
        try:
            assert s.recv(1) == b""  # closed by the proxy
        except ConnectionResetError:
            pass
        with pytest.raises(ConnectionRefusedError):
            laptop_connect(net, proxy_addr)
    finally:
        lnk.end()
        s.close()
    again = laptop_connect(net, proxy_addr)
    assert round_trip(again) < 1.0
    again.close()


def test_the_brain_in_the_laptops_namespace_reaches_the_router_only_through_the_proxy(net, tmp_path):
    with Rig(tmp_path, net, latency_ms=20, jitter_ms=5) as rig:
        rig.start_robot(MAZES_DIR / "l-turn.maze", record=False)
        seen = []
        session = rig.observer()
        sub = session.liveliness().declare_subscriber(
            "hex/hex1/alive/brain/**", lambda s: seen.append((time.monotonic(), s.kind == zenoh.SampleKind.DELETE)),
            history=True)
        stats = []
        sub2 = session.declare_subscriber("hex/hex1/brain/stats", lambda s: stats.append(time.monotonic()))
        brain = rig.start_brain()
        deadline = time.monotonic() + 40
        while not stats:
            assert brain.poll() is None, Path(brain.log_path).read_text()[-1500:]
            assert time.monotonic() < deadline, "no brain/stats at the robot within 40 s"
            time.sleep(0.1)
        assert os.stat(f"/proc/{brain.pid}/ns/net").st_ino == net.inode("laptop")
        assert os.stat(f"/proc/{rig.procs['edge'].pid}/ns/net").st_ino == net.inode("robot")
        # cut at the proxy: the brain's session drops, so the edge loses its token
        t0 = time.monotonic()
        rig.link.begin(FAULTS["reset8"])
        try:
            deadline = time.monotonic() + 10
            while not [t for t, gone in seen if gone and t >= t0]:
                assert time.monotonic() < deadline, "the brain's token stayed with the proxy disabled"
                time.sleep(0.05)
            t_cut = time.monotonic()
            time.sleep(1.0)
            assert not [t for t in stats if t > t_cut + 0.5], "brain/stats kept coming with the proxy disabled"
        finally:
            rig.link.end()
        sub.undeclare()
        sub2.undeclare()
