"""Bit flips on the virtual SPI bus, end to end: the simulator (both firmwares in the loop, real
time, in this process), `hexwire edge --bus sim` as a process, and between them FlipProxy, a proxy
of the virtual SPI bus (DESIGN.md: 4-byte BE clock Hz, 2-byte BE length, N MOSI bytes -> N MISO
bytes) that flips bits in both directions.

Rate: `rate` is the expected number of flipped bits per byte: every bit of every byte, MOSI and
MISO, is flipped independently with probability rate/8 (at 5e-2, about 4.9 % of the bytes carry at
least one flip, some two or more), from a seeded generator per unit and direction.

The robot stands: nothing but the edge's own stop keep-alives and polls goes to it. The test then
checks against the truth the proxy keeps (the bytes before it flipped them):
- no corrupted command executed: whenever the motor unit's engine ACKed a frame (its frames_ok
  counter, read from the host library after each transfer), the frame's bytes as the firmware saw
  them are the edge's true bytes; every walk the mailbox took is the stop; no neutral or speed
  command was taken; and the simulator's true pose does not move;
- no corrupted reply published: every reply frame the edge published without an error on
  spi/<unit>/frame is a run of the true MISO bytes of that unit, and every sensor/ranges sample
  equals one decoded from a true sensor reply.

`.venv/bin/python tests/test_bitflip.py --protocol 2016` runs the same rig with the edge in 2016 form
and prints the figures (README: the SPI frame protocol)."""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import random
import socket
import struct
import subprocess
import sys
import threading
import time
from collections import Counter, deque
from pathlib import Path

import pytest

from hexwire.edge.messages import sensor_ranges
from hexwire.frame import Decoder, Frame, decode
from hexwire.frame.fields import values
from hexwire.maze import parse
from hexwire.zsession import open_session

from sim_helpers import serve_in_background
from zenoh_helpers import free_port

HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
LIBS = Path(__file__).resolve().parents[1] / "build" / "host"
HEADER = struct.Struct(">IH")
SOCKETS = {"motor": "spi0.0.sock", "sensor": "spi1.0.sock"}
CORRIDOR = "# name: bitflip corridor\n# tile: 0.80\n+--+--+--+--+\n|>           \n+--+--+--+--+\n"
WARMUP_S = 8.0  # boot, servo scan and stand-up before the pose must hold still


class FlipProxy:
    """Serves SOCKETS in listen_dir, forwards each transfer to the same socket in upstream_dir.
    `log[unit]` keeps (true mosi, mosi as sent on, true miso, miso as returned) per transfer;
    `pending[unit]` hands (true mosi, mosi as sent on) to whoever watches the slave's side."""

    def __init__(self, upstream_dir: Path, listen_dir: Path, rate: float, seed: int):
        if not 0 <= rate <= 8:
            raise ValueError(f"rate {rate}: expected flips per byte, 0..8")
        self.p = rate / 8
        self.any_p = 1 - (1 - self.p) ** 8  # a byte gets at least one flip
        self.log = {u: [] for u in SOCKETS}
        self.pending = {u: deque() for u in SOCKETS}
        self.flips = Counter()
        self._rng = {(u, d): random.Random(f"{seed}/{u}/{d}") for u in SOCKETS for d in ("mosi", "miso")}
        self._stop = threading.Event()
        self._listeners = []
        self._threads = []
        for unit, name in SOCKETS.items():
            ls = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            ls.bind(str(listen_dir / name))
            ls.listen(2)
            ls.settimeout(0.2)
            self._listeners.append(ls)
            t = threading.Thread(target=self._serve, args=(unit, ls, upstream_dir / name), daemon=True)
            t.start()
            self._threads.append(t)

    def flip(self, unit: str, direction: str, data: bytes) -> bytes:
        rng, out = self._rng[unit, direction], bytearray(data)
        for i in range(len(out)):
            if rng.random() >= self.any_p:
                continue
            mask = 0
            while not mask:  # at least one flip: the per-bit draws, conditioned by rejection
                mask = sum(1 << b for b in range(8) if rng.random() < self.p)
            out[i] ^= mask
            self.flips[unit, direction] += bin(mask).count("1")
        return bytes(out)

    @staticmethod
    def _read(sock: socket.socket, n: int) -> bytes | None:
        out = b""
        while len(out) < n:
            chunk = sock.recv(n - len(out))
            if not chunk:
                return None
            out += chunk
        return out

    def _serve(self, unit: str, ls: socket.socket, upstream: Path) -> None:
        while not self._stop.is_set():
            try:
                down, _ = ls.accept()
            except socket.timeout:
                continue
            down.settimeout(None)
            up = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            up.connect(str(upstream))
            try:
                while True:
                    head = self._read(down, HEADER.size)
                    if head is None:
                        break
                    hz, n = HEADER.unpack(head)
                    mosi = self._read(down, n)
                    if mosi is None:
                        break
                    seen = self.flip(unit, "mosi", mosi)
                    self.pending[unit].append((mosi, seen))
                    up.sendall(head + seen)
                    miso = self._read(up, n)
                    if miso is None:
                        break
                    back = self.flip(unit, "miso", miso)
                    self.log[unit].append((mosi, seen, miso, back))
                    down.sendall(back)
            except OSError:
                pass
            finally:
                down.close()
                up.close()

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(2)
        for ls in self._listeners:
            ls.close()


class Mailbox(ctypes.Structure):
    """spi_mailbox_t of firmware/motor/spi_link.h."""
    _fields_ = [("x", ctypes.c_int8), ("y", ctypes.c_int8), ("rot", ctypes.c_int8), ("auto_", ctypes.c_uint8),
                ("walks", ctypes.c_uint8), ("neutrals", ctypes.c_uint8), ("speeds", ctypes.c_uint8),
                ("speed", ctypes.c_uint16), ("obstacle", ctypes.c_uint8)]


def _frame_end(data: bytes) -> int:
    """Index after the first frame of a master's transfer (garbage byte, frame, ...)."""
    dec = Decoder()
    for i, b in enumerate(data):
        if isinstance(dec.feed(b), Frame):
            return i + 1
    raise ValueError(f"no frame in {data.hex(' ')}")


class FirmwareWatch:
    """Wraps the simulator's spi_transfer (it runs in the SPI server's thread, as the firmware
    does): after each transfer it reads what the motor unit took and records the truth pose."""

    def __init__(self, sim, proxy: FlipProxy):
        self.sim, self.proxy = sim, proxy
        lib = sim.motor.lib
        self._counts = lib.spi_link_frame_counts
        self._counts.argtypes = [ctypes.POINTER(ctypes.c_uint16), ctypes.POINTER(ctypes.c_uint16)]
        self._take = lib.spi_link_take
        self._take.argtypes = [ctypes.POINTER(Mailbox)]
        self.corrupted_accepted: list[str] = []
        self.accepted = Counter()
        self.poses: list[tuple[float, dict]] = []
        self._orig = sim.spi_transfer
        sim.spi_transfer = self.transfer

    def frames_ok(self) -> int:
        ok, failed = ctypes.c_uint16(), ctypes.c_uint16()
        self._counts(ctypes.byref(ok), ctypes.byref(failed))
        return ok.value

    def mailbox(self) -> Mailbox:
        m = Mailbox()
        self._take(ctypes.byref(m))
        return m

    def transfer(self, unit: str, hz: int, mosi: bytes) -> bytes:
        true, seen = self.proxy.pending[unit].popleft()
        assert seen == mosi, "the proxy and the simulator disagree on the order of transfers"
        if unit != "motor":
            return self._orig(unit, hz, mosi)
        ok0, box0 = self.frames_ok(), self.mailbox()
        miso = self._orig(unit, hz, mosi)
        taken, box = (self.frames_ok() - ok0) & 0xFFFF, self.mailbox()
        wrong = []
        if taken:
            self.accepted["frames"] += taken
            end = _frame_end(true) if any(true) else 0
            if taken > 1 or end == 0 or seen[:end] != true[:end]:
                wrong.append(f"took {taken} frame(s) from {seen.hex(' ')}, the edge sent {true.hex(' ')}")
        if box.walks != box0.walks:
            self.accepted["walks"] += (box.walks - box0.walks) & 0xFF
            if (box.x, box.y, box.rot, box.auto_) != (0, 0, 0, 0):
                wrong.append(f"walk x {box.x} y {box.y} rotation {box.rot} (hundredths) auto {box.auto_}")
        if (box.neutrals, box.speeds, box.obstacle) != (box0.neutrals, box0.speeds, box0.obstacle):
            wrong.append("a neutral, speed or obstacle gait command taken")
        if wrong:
            self.corrupted_accepted.append("; ".join(wrong))
        if not self.poses or self.sim.time_s - self.poses[-1][0] >= 0.1:
            self.poses.append((self.sim.time_s, self.sim.truth()))
        return miso


def run_rig(tmp: Path, protocol: str, seconds: float, rate: float, seed: int) -> dict:
    """The whole rig for `seconds` after the warm-up; returns the figures and what went wrong."""
    from hexwire.sim.simulator import Simulator
    from hexwire.sim.spi_server import SpiServer

    sim_dir, proxy_dir = tmp / "sim", tmp / "proxy"
    sim_dir.mkdir()
    proxy_dir.mkdir()
    sim = Simulator(parse(CORRIDOR, "bitflip.maze"), seed=seed)
    server = SpiServer(sim, sim_dir, rate=1.0, log=lambda msg: None)
    proxy = FlipProxy(sim_dir, proxy_dir, rate, seed)
    watch = FirmwareWatch(sim, proxy)
    finish_server = serve_in_background(server)

    samples = []
    session = open_session()  # the first session: the hub the edge joins
    sub = session.declare_subscriber("hex/hex1/**", lambda s: samples.append((str(s.key_expr), json.loads(s.payload.to_bytes()))))
    edge = subprocess.Popen(HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", str(proxy_dir), "--no-button", "--node-id",
                                       "bitflip", "--protocol", protocol], stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(WARMUP_S + seconds)
    finally:
        edge.terminate()
        edge_log = edge.communicate(timeout=20)[1]
        finish_server()
        sub.undeclare()
        session.close()
        proxy.close()
    return report(proxy, watch, samples, edge.returncode, edge_log)


def report(proxy: FlipProxy, watch: FirmwareWatch, samples: list, rc: int, edge_log: str) -> dict:
    true_stream = {u: b"".join(t[2] for t in proxy.log[u]) for u in SOCKETS}
    true_ranges = []
    log = proxy.log["sensor"]
    for i, (mosi, _, miso, _) in enumerate(log):
        try:
            end = _frame_end(mosi)
            req = decode(mosi[:end])
        except Exception:
            continue
        if req.payload != b"\x24" or len(miso) <= end or miso[end] not in (0x0F, 0xEA, 0xDA):
            continue
        reply = miso[end + 1:]
        if not reply and i + 1 < len(log):  # pre-emption (the default): the reply is the next transfer
            reply = log[i + 1][2]
        dec = Decoder()
        for b in reply:
            out = dec.feed(b)
            if out is not None:
                if isinstance(out, Frame):
                    true_ranges.append(sensor_ranges(values(out)))
                break
    bad_frames, bad_ranges, published = [], [], Counter()
    for key, m in samples:
        if key.endswith("/frame") and m["direction"] == "miso" and m["error"] is None:
            published["reply_frames"] += 1
            if bytes.fromhex(m["bytes"]) not in true_stream[m["unit"]]:
                bad_frames.append(f"{m['unit']} {m['message']} {m['bytes']}")
        elif key.endswith("sensor/ranges"):
            published["sensor_ranges"] += 1
            if {k: m[k] for k in ("ir_down", "ir_fl", "ir_bl", "ir_fr", "ir_br", "lidar")} not in true_ranges:
                bad_ranges.append(f"sensor/ranges {m}")
    stats = [m for key, m in samples if key.endswith("edge/stats")]
    still = [p for t, p in watch.poses if t >= WARMUP_S]
    moved = {k: max(p[k] for p in still) - min(p[k] for p in still) for k in ("x", "y", "heading")} if still else None
    return {
        "transfers": {u: len(v) for u, v in proxy.log.items()},
        "bytes_each_way": {u: sum(len(t[0]) for t in v) for u, v in proxy.log.items()},
        "flips": {f"{u}.{d}": n for (u, d), n in sorted(proxy.flips.items())},
        "accepted": dict(watch.accepted), "published": dict(published),
        "corrupted_commands_executed": watch.corrupted_accepted, "corrupted_reply_frames_published": bad_frames,
        "corrupted_sensor_ranges_published": bad_ranges,
        "moved_after_warmup": moved, "pose_samples": len(still),
        "edge_errors": stats[-1]["errors"] if stats else None, "edge_rc": rc, "edge_log": edge_log,
    }


@pytest.fixture
def private_hub(monkeypatch):
    if not (LIBS / "libsensor.so").exists() or not (LIBS / "libmotor.so").exists():
        pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
    monkeypatch.setenv("HEXWIRE_ZENOH_PORT", str(free_port()))


def test_proxy_flips_at_the_stated_rate():
    proxy_rng_check = FlipProxy.__new__(FlipProxy)
    proxy_rng_check.p, proxy_rng_check.any_p = 0.05 / 8, 1 - (1 - 0.05 / 8) ** 8
    proxy_rng_check.flips = Counter()
    proxy_rng_check._rng = {("motor", "mosi"): random.Random(0)}
    n = 400_000
    out = proxy_rng_check.flip("motor", "mosi", bytes(n))
    hit = sum(1 for b in out if b)
    assert proxy_rng_check.flips["motor", "mosi"] / n == pytest.approx(0.05, rel=0.03)  # flips per byte
    assert hit / n == pytest.approx(1 - (1 - 0.05 / 8) ** 8, rel=0.03)                 # bytes hit: 4.9 %
    assert sum(bin(b).count("1") for b in out) == proxy_rng_check.flips["motor", "mosi"]


def test_v2_at_5e_2_flips_per_byte_for_20_s_nothing_corrupted_gets_through(private_hub, tmp_path):
    """20 s here (about 500 flips each way); `python tests/test_bitflip.py --protocol v2` runs the
    same rig for 60 s and prints its figures."""
    r = run_rig(tmp_path, "v2", 20.0, 0.05, seed=11)
    summary = {k: v for k, v in r.items() if k != "edge_log"}
    assert r["edge_rc"] == 0 and "Traceback" not in r["edge_log"], r["edge_log"]
    assert r["corrupted_commands_executed"] == [], summary
    assert r["corrupted_reply_frames_published"] == [] and r["corrupted_sensor_ranges_published"] == [], summary
    # the rig did its job: both directions were hit, the firmware took frames, the edge published
    assert min(r["flips"].values()) > 100, summary
    assert r["accepted"].get("walks", 0) > 30 and r["published"].get("sensor_ranges", 0) > 10, summary
    crc = sum(v for k, v in r["edge_errors"].items() if k.endswith("reply_crc"))
    assert crc > 0 and r["edge_errors"].get("sensor.v2_switched", 0) >= 1, summary
    assert r["pose_samples"] > 100 and all(abs(v) < (0.002 if k != "heading" else 0.01)
                                           for k, v in r["moved_after_warmup"].items()), summary


def main() -> int:
    import tempfile

    ap = argparse.ArgumentParser(description="the bit-flip rig of this test file, printing its figures")
    ap.add_argument("--protocol", choices=("v2", "2016"), default="2016")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=0.05, help="expected bit flips per byte (default 0.05)")
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args()
    os.environ["HEXWIRE_ZENOH_PORT"] = str(free_port())
    with tempfile.TemporaryDirectory() as tmp:
        r = run_rig(Path(tmp), args.protocol, args.seconds, args.rate, args.seed)
    log = r.pop("edge_log")
    lists = ("corrupted_commands_executed", "corrupted_reply_frames_published", "corrupted_sensor_ranges_published")
    print(json.dumps({**r, **{k: len(r[k]) for k in lists}, "examples": {k: r[k][:4] for k in lists}}, indent=2))
    if r["edge_rc"] != 0:
        print(log, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
