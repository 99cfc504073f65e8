"""Edge daemon figures, printed side by side in one run (a benchmark, not a test):

1. one poll cycle (sensor_data request + busy_rotating request + walk keep-alive): its bus time at
   25 kHz and at 1 MHz (above the units' SPI cap, robot.json spi.max_hz, which the edge refuses: a
   what-if for a faster SPI interrupt), the edge's own CPU time for it (transactions, core, JSON of
   every message it publishes; the slave is a replay of recorded answers, so its emulation is not
   counted), and CPU / bus as a ratio;
2. the latency from a frame's last byte to its zenoh sample in another session on loopback
   (median and p99), with the edge node live on scripted buses paced in real time, on the plain
   path (peers on tcp, the default) and on the secure one (the edge a router with robot.json5 of
   `hexwire keys`: TLS, client certificates, access control; the watcher an observer client),
   side by side.

    .venv/bin/python bench/bench_edge.py [--seconds S]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from hexwire import schemas
from hexwire.edge import zconfig
from hexwire.edge.clock import ManualClock, MonotonicClock
from hexwire.edge.config import EdgeConfig
from hexwire.edge.core import Message, Publish
from hexwire.edge.messages import walk_frame
from hexwire.edge.node import EdgeNode
from hexwire.edge.runner import EdgeRunner
from hexwire.edge.scripted import scripted_buses
from hexwire.edge.transactions import Job, reply_head_len
from hexwire.frame import to_v2
from hexwire.keys.store import Deployment
from hexwire.tlsconfig import prepare

CYCLE = [("sensor", Job.request("sensor_data", 0x24)), ("motor", Job.request("busy_rotating", 0x03)),
         ("motor", Job("keepalive", walk_frame(0.5, 0.0, 0.0, False)))]


class ReplayBus:
    """Answers each MOSI with the MISO the scripted slave gave it once, advancing the clock."""

    def __init__(self, inner, clock: ManualClock):
        self.inner, self.clock, self.hz, self.cache = inner, clock, inner.hz, {}

    def xfer(self, mosi: bytes) -> bytes:
        if mosi not in self.cache:
            self.cache[mosi] = self.inner.xfer(mosi)
        else:
            self.clock.advance_ns(len(mosi) * 8 * 1_000_000_000 // self.hz)
        return self.cache[mosi]


def edge_config(hz: int) -> EdgeConfig:
    """The defaults at hz, past the units' SPI cap check (1 MHz is a what-if, refused live)."""
    return dataclasses.replace(EdgeConfig.defaults(), spi_hz=hz)


def cycle_figures(hz: int, cycles: int) -> tuple[float, float]:
    """(bus seconds, edge CPU seconds) per poll cycle at hz."""
    cfg = edge_config(hz)
    clock = ManualClock()
    buses = {u: ReplayBus(b, clock) for u, b in scripted_buses(clock, hz).items()}
    runner = EdgeRunner(buses, clock, cfg)
    runner.step([Message("cmd_walk", {"stamp_ns": 0, "seq": 0, "x": 0.5, "y": 0.0, "rotation": 0.0, "source": "console"})])
    core, links = runner.core, runner.links

    def one():
        for unit, job in CYCLE:
            res = links[unit].run(job)
            for out in core.on_result(unit, res, res.end_ns):
                if isinstance(out, Publish):
                    schemas.canonical_json(out.payload)
    one()  # warm the replay cache
    bus0 = sum(link.stats.bus_s for link in links.values())
    t0 = time.process_time()
    for _ in range(cycles):
        one()
    cpu = (time.process_time() - t0) / cycles
    bus = (sum(link.stats.bus_s for link in links.values()) - bus0) / cycles
    return bus, cpu


def sessions(tls: bool, folder: Path) -> tuple[zenoh.Config, zenoh.Config]:
    """(the edge's config, the watcher's): plain peers on tcp, or robot.json5 and an observer's
    config made by `hexwire keys` in `folder`."""
    with __import__("socket").socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    if not tls:
        endpoint = f"tcp/127.0.0.1:{port}"
        return zconfig.load(listen=[endpoint]), zconfig.load(connect=[endpoint])
    d = Deployment(folder / f"keys-{port}")
    d.init("hex1", f"tls/127.0.0.1:{port}")
    d.issue("bench", "observer")
    return prepare(d.dir / "robot.json5").config, prepare(d.dir / "bench.json5").config


def latency(seconds: float, hz: int, tls: bool = False, folder: Path | None = None) -> dict[str, list[float]]:
    """Last byte -> sample, in ms, per key, with the node live on real-time scripted buses."""
    edge_conf, watcher_conf = sessions(tls, folder)
    cfg = edge_config(hz)
    clock = MonotonicClock()
    node = EdgeNode(EdgeRunner(scripted_buses(clock, hz, real_time=True), clock, cfg),
                    zenoh.open(edge_conf), node_id="bench")
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    got: dict[str, list[float]] = {}
    lock = threading.Lock()

    def on(sample):
        arrived = time.monotonic_ns()
        msg = __import__("json").loads(sample.payload.to_bytes())
        with lock:
            got.setdefault(str(sample.key_expr).split("/", 2)[2], []).append((arrived - msg["stamp_ns"]) / 1e6)

    watcher = zenoh.open(watcher_conf)
    watcher.declare_subscriber("hex/hex1/**", on)
    time.sleep(1.0)  # connect, then measure
    with lock:
        got.clear()
    time.sleep(seconds)
    node.stop()
    thread.join(5)
    node.close()
    watcher.close()
    return got


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def cycle_bytes(job: Job) -> int:
    """Bytes of one transaction in v2 form: garbage byte, frame, ACK slot, a fixed-length reply."""
    return 1 + len(to_v2(job.frame)) + 1 + (reply_head_len(job.reply_id, True) if job.reply_id else 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="latency measurement time (default 3)")
    ap.add_argument("--cycles", type=int, default=2000, help="poll cycles timed for CPU (default 2000)")
    args = ap.parse_args()
    print("poll cycle = sensor_data request + busy_rotating request + walk keep-alive "
          f"({sum(cycle_bytes(j) for _, j in CYCLE)} bytes in v2 form)")
    print(f"{'SPI clock':>10} {'bus time/cycle':>15} {'edge CPU/cycle':>15} {'CPU/bus':>8} {'max cycles/s':>13}")
    for hz in (25_000, 1_000_000):
        bus, cpu = cycle_figures(hz, args.cycles)
        print(f"{hz / 1000:>8g}kHz {bus * 1e3:>12.3f} ms {cpu * 1e3:>12.3f} ms {cpu / bus:>8.3f} {1 / (bus + cpu):>13.0f}")
    with tempfile.TemporaryDirectory() as tmp:
        for hz in (25_000, 1_000_000):
            plain = latency(args.seconds, hz)
            tls = latency(args.seconds, hz, tls=True, folder=Path(tmp))
            print(f"latency, last byte -> zenoh sample at {hz / 1000:g} kHz (loopback, {args.seconds:g} s each): "
                  "plain (tcp peers)  |  TLS (router with robot.json5, observer client)")
            for key in ("sensor/ranges", "spi/sensor/frame", "motor/status", "spi/motor/frame"):
                row = []
                for lat in (plain, tls):
                    v = lat.get(key, [])
                    row.append(f"n={len(v):>5}  median {statistics.median(v):6.3f} ms  p99 {pct(v, 0.99):6.3f} ms"
                               if v else f"{'no samples':<40}")
                print(f"  {key:<18} {row[0]}  |  {row[1]}")

if __name__ == "__main__":
    main()
