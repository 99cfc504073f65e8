"""The two hosts of the link rig: the robot side and the laptop side, each in a network namespace
of its own, joined to this host (where the fault proxy runs) by a veth pair each:

    robot ns  10.26.K.2 --veth-- 10.26.K.1  host (toxiproxy)  10.26.K.129 --veth-- 10.26.K.130  laptop ns

Neither namespace has a route beyond its own /25, so the laptop side reaches the robot only
through the proxy's listener on 10.26.K.129, whatever the host's forwarding says. K is claimed by
`ip netns add` itself (it fails when the name exists), so rigs side by side never share one; a
rig whose owner died is cleared when its K comes round again. Where namespaces cannot be made
(not root, no iproute2, a sandbox without CAP_NET_ADMIN), `Topology.loopback()` puts both sides on
127.0.0.1: the same processes and proxy, without the separation."""

from __future__ import annotations

import ctypes
import os
import shutil
import socket
import subprocess
import threading
from dataclasses import dataclass, field
from pathlib import Path

OWNERS = Path("/run/hexwire-link-rig")  # K.pid: the process that made rig K
SLOTS = range(1, 250)
SIDES = ("robot", "laptop")
CLONE_NEWNET = 0x40000000
_libc = ctypes.CDLL(None, use_errno=True)


class NetnsError(RuntimeError):
    """The namespaces could not be made; the message says which command failed and why."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if check and r.returncode != 0:
        raise NetnsError(f"`ip {' '.join(args)}` failed: {(r.stderr or r.stdout).strip()}")
    return r


@dataclass
class Topology:
    """Where each side lives. `namespaces` maps a side to its namespace (empty on loopback);
    `robot_addr` is where the robot side listens, seen from the robot side and from this host;
    `proxy_addr` is where the laptop side finds the proxy; `host_robot_addr` is this host's end of
    the robot's pair, the proxy's way to the robot."""

    slot: int | None
    robot_addr: str
    host_robot_addr: str
    proxy_addr: str
    laptop_addr: str
    namespaces: dict[str, str] = field(default_factory=dict)
    veths: dict[str, str] = field(default_factory=dict)  # side -> the host's end of its pair
    why_loopback: str | None = None

    @classmethod
    def loopback(cls, why: str) -> Topology:
        return cls(None, "127.0.0.1", "127.0.0.1", "127.0.0.1", "127.0.0.1", why_loopback=why)

    @classmethod
    def make(cls) -> Topology:
        """Two namespaces and two veth pairs; NetnsError (with the reason) when the machine says no."""
        if os.geteuid() != 0:
            raise NetnsError("network namespaces need root (ip netns add); running as uid %d" % os.geteuid())
        if shutil.which("ip") is None:
            raise NetnsError("no `ip` command (Debian's iproute2) on PATH")
        slot = _claim()
        try:
            return _build(slot)
        except BaseException:
            _remove(slot)
            raise

    @property
    def isolated(self) -> bool:
        return bool(self.namespaces)

    def prefix(self, side: str) -> list[str]:
        """argv prefix that runs a command on SIDE ("robot", "laptop"; "host" for this host)."""
        ns = self.namespaces.get(side)
        return ["ip", "netns", "exec", ns] if ns else []

    def socket(self, side: str) -> socket.socket:
        """A TCP socket of SIDE's network namespace, for this process to use from any thread: made
        by a thread of its own that joined the namespace (setns moves only the calling thread, and
        a socket stays in the namespace it was made in)."""
        ns = self.namespaces.get(side)
        if ns is None:
            return socket.socket()
        made: list = []

        def enter():
            try:
                fd = os.open(f"/run/netns/{ns}", os.O_RDONLY)
                try:
                    if _libc.setns(fd, CLONE_NEWNET) != 0:
                        raise OSError(ctypes.get_errno(), f"setns into {ns}: {os.strerror(ctypes.get_errno())}")
                finally:
                    os.close(fd)
                made.append(socket.socket())
            except OSError as exc:
                made.append(exc)

        th = threading.Thread(target=enter)
        th.start()
        th.join()
        if isinstance(made[0], OSError):
            raise NetnsError(str(made[0]))
        return made[0]

    def inode(self, side: str) -> int:
        """The namespace's inode, as /proc/<pid>/ns/net of a process in it shows."""
        return os.stat(f"/run/netns/{self.namespaces[side]}").st_ino

    def describe(self) -> str:
        if not self.isolated:
            return f"loopback (no namespaces: {self.why_loopback})"
        return (f"namespaces {self.namespaces['robot']} ({self.robot_addr}) and {self.namespaces['laptop']} "
                f"({self.laptop_addr}), the proxy on this host at {self.proxy_addr}")

    def close(self) -> None:
        if self.slot is not None:
            _remove(self.slot)
            self.slot = None

    def __enter__(self) -> Topology:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _names(slot: int) -> dict[str, str]:
    return {"robot": f"hexwire-robot-{slot}", "laptop": f"hexwire-laptop-{slot}"}


def _veth(side: str, slot: int) -> str:
    return f"hx{side[0]}{slot}"  # the host's end; at most 15 characters


def _claim() -> int:
    """The first free slot: `ip netns add` of its robot namespace is the lock."""
    OWNERS.mkdir(parents=True, exist_ok=True)
    existing = set(_ip("netns", "list").stdout.split())
    start = os.getpid() % len(SLOTS)
    last_error = ""
    for k in range(len(SLOTS)):
        slot = SLOTS[(start + k) % len(SLOTS)]
        name = _names(slot)["robot"]
        if name in existing:
            if _owner_alive(slot):
                continue
            _remove(slot)  # left behind by a rig whose process died
        r = _ip("netns", "add", name, check=False)
        if r.returncode == 0:
            (OWNERS / f"{slot}.pid").write_text(str(os.getpid()))
            return slot
        last_error = r.stderr.strip()
        if "File exists" not in last_error:
            raise NetnsError(f"`ip netns add {name}` failed: {last_error}")
    raise NetnsError(f"no free rig slot in {SLOTS.start}..{SLOTS.stop - 1} ({last_error})")


def _owner_alive(slot: int) -> bool:
    try:
        pid = int((OWNERS / f"{slot}.pid").read_text())
    except (OSError, ValueError):
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _build(slot: int) -> Topology:
    ns = _names(slot)
    _ip("netns", "add", ns["laptop"])
    net = f"10.26.{slot}"
    ends = {"robot": (f"{net}.1", f"{net}.2"), "laptop": (f"{net}.129", f"{net}.130")}
    veths = {}
    for side in SIDES:
        host_end, inside = _veth(side, slot), "veth0"
        host_addr, ns_addr = ends[side]
        _ip("link", "add", host_end, "type", "veth", "peer", "name", inside, "netns", ns[side])
        _ip("addr", "add", f"{host_addr}/25", "dev", host_end)
        _ip("link", "set", host_end, "up")
        _ip("-n", ns[side], "addr", "add", f"{ns_addr}/25", "dev", inside)
        _ip("-n", ns[side], "link", "set", inside, "up")
        _ip("-n", ns[side], "link", "set", "lo", "up")
        veths[side] = host_end
    return Topology(slot, robot_addr=ends["robot"][1], host_robot_addr=ends["robot"][0],
                    proxy_addr=ends["laptop"][0], laptop_addr=ends["laptop"][1], namespaces=ns, veths=veths)


def _remove(slot: int) -> None:
    for side in SIDES:
        _ip("link", "del", _veth(side, slot), check=False)  # deleting one end removes its peer
    for name in _names(slot).values():
        _ip("netns", "del", name, check=False)
    (OWNERS / f"{slot}.pid").unlink(missing_ok=True)
