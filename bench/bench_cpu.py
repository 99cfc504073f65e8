"""The Pi's budget (issue #17; prints figures, not a test): the live stack's CPU per simulated second,
the old poll schedule beside the new in one run, with the work done and the top functions of edge
and brain.

For each schedule the stack of `hexwire run`, as processes on a private loopback zenoh hub
(HEXWIRE_ZENOH_PORT; this process's session is the hub, and it stands in for the console: it
subscribes to the console's keys and no others): `hexwire sim` (paced in
real time), `hexwire edge --bus sim`, `hexwire brain` and `hexwire record`. The brain drives
(mode auto) through the maze. After --warmup-s (boot, stand-up) each process's CPU time (user +
system, /proc/<pid>/stat) is read at the start and the end of --sim-s simulated seconds (the
stamp_ns of sim/truth), and its context switches (each a sleep and a wake-up, which on this VM
cost more CPU than most of the Python around them), beside what was done meanwhile: the edge's
polls per unit (edge/stats poll_hz), the messages it published, the brain's inputs and decisions. Then --profile-s more
seconds under cProfile (bench/profiled.py: switched on and off by signals, so start-up is not in
it and the CPU figures are not inflated by it) and the top functions of edge and brain.

Schedules: old = `--poll-schedule bus-ceiling --no-preempt` (the edge before issue 17: the sensor
polled as fast as the bus allows); new = the live default (robot.json edge: poll_schedule units,
preempt on).

--repeat N runs each schedule N times, alternating old and new, and prints medians (the profiles
are the first run's).

This VM's pace moves by 10-30 % within a minute (other tenants: a fixed loop of pure Python takes
107-161 ms, idle, 2 s apart), and every figure with it. So a probe thread in this process times a
fixed workload (the JSON of a sensor_ranges message, PROBE_ROUNDS times, its thread CPU time) every
PROBE_EVERY_S; each run's pace is the median of the probe during its measurement, and edge + brain
is printed once more adjusted to the run set's median pace (a run at a slow moment counts as at the
typical one). The verdict is on the figures as measured.

    .venv/bin/python bench/bench_cpu.py [--sim-s 20] [--warmup-s 6] [--profile-s 10] [--top 10] [--repeat 1]
"""

from __future__ import annotations

import argparse
import collections
import io
import json
import os
import pstats
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from children import free_port, start, stop

from hexwire import schemas
from hexwire.ops.console.hub import SUBSCRIBED as CONSOLE_SUBSCRIBED
from hexwire.maze import MAZES_DIR

HERE = Path(__file__).resolve().parent
HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
PROFILED = [sys.executable, str(HERE / "profiled.py")]
MAZE = MAZES_DIR / "training.maze"
SCHEDULES = (("old", "bus-ceiling, no pre-emption", ["--poll-schedule", "bus-ceiling", "--no-preempt"]),
             ("new", "live default (units, pre-emption)", []))
PROCS = ("sim", "edge", "edge main thread", "brain", "brain main thread", "recorder")
TICK = os.sysconf("SC_CLK_TCK")
TARGET_SHARE = 0.05  # edge + brain: at most 5 % of one core
MIN_RANGES_HZ = 20.0


def cpu_s(pid: int, thread: int | None = None) -> float:
    """User + system CPU seconds of pid so far: all its threads, or only `thread` (a task id)."""
    path = f"/proc/{pid}/stat" if thread is None else f"/proc/{pid}/task/{thread}/stat"
    with open(path) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def switches(pid: int, thread: int | None = None) -> int:
    """Context switches (voluntary + involuntary) of pid so far: its live threads, or only `thread`.
    Each is a sleep and a wake-up, which on this VM costs more than a little Python (bench/README)."""
    tasks = [str(thread)] if thread is not None else os.listdir(f"/proc/{pid}/task")
    n = 0
    for t in tasks:
        try:
            with open(f"/proc/{pid}/task/{t}/status") as f:
                n += sum(int(line.split()[1]) for line in f if "ctxt_switches:" in line)
        except FileNotFoundError:
            pass  # a thread that ended meanwhile
    return n


def per_process(read, procs: dict) -> dict:
    """read(pid[, thread]) of each process, and of the main thread of edge and brain (where Python
    runs their loop; the rest is zenoh's threads): cpu_s or switches."""
    out = {n: read(p.pid) for n, p in procs.items()}
    for n in ("edge", "brain"):
        out[f"{n} main thread"] = read(procs[n].pid, procs[n].pid)
    return out


class Hub:
    """Stands in for the console of `hexwire run`: subscribes to what it subscribes to (and
    brain/stats, once a second), no more, so every process sends what it would send live; counts
    the samples by key and keeps the latest sim/truth stamp, edge/stats and brain/stats. The raw
    frames, which the console does not take, are counted from edge/stats."""

    def __init__(self, session, robot: str):
        self.robot = robot
        self.lock = threading.Lock()
        self.counts: collections.Counter = collections.Counter()
        self.truth_ns = 0
        self.exited = False
        self.stats: list[dict] = []
        self.brain_stats: dict | None = None
        self.brain_alive = False
        self._prefix = f"hex/{robot}/"
        keys = [schemas.key(n, robot) for n in (*CONSOLE_SUBSCRIBED, "brain_stats")]
        self._subs = [session.declare_subscriber(k, self._on) for k in keys]
        self._subs.append(session.liveliness().declare_subscriber(schemas.key("alive", robot, role="brain", id="*"),
                                                                  self._on_alive, history=True))

    def _on_alive(self, _sample) -> None:
        self.brain_alive = True

    def _on(self, sample) -> None:
        key = str(sample.key_expr)[len(self._prefix):]
        with self.lock:
            self.counts[key] += 1
        if key == "sim/truth":
            m = json.loads(sample.payload.to_bytes())
            with self.lock:
                self.truth_ns, self.exited = m["stamp_ns"], m["exited"]
        elif key == "edge/stats":
            m = json.loads(sample.payload.to_bytes())
            with self.lock:
                self.stats.append(m)
        elif key == "brain/stats":
            with self.lock:
                self.brain_stats = json.loads(sample.payload.to_bytes())

    def snapshot(self) -> dict:
        with self.lock:
            return {"counts": collections.Counter(self.counts), "truth_ns": self.truth_ns, "n_stats": len(self.stats),
                    "brain_inputs": sum((self.brain_stats or {}).get("inputs", {}).values())}

    def wait_sim(self, until_ns: int, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while self.truth_ns < until_ns:
            if time.monotonic() > end:
                raise SystemExit(f"bench_cpu: the simulator's time did not reach {until_ns / 1e9:.1f} s")
            time.sleep(0.02)




def _wait(what: str, ready, procs: dict, timeout_s: float = 40.0) -> None:
    end = time.monotonic() + timeout_s
    while not ready():
        for name, p in procs.items():
            if p.poll() is not None:
                raise SystemExit(f"bench_cpu: the {name} exited ({p.returncode}); see {p.log_path}")
        if time.monotonic() > end:
            raise SystemExit(f"bench_cpu: {what} did not happen within {timeout_s:g} s")
        time.sleep(0.05)


PROBE_ROUNDS = 1000   # about 5 ms of CPU on this machine
PROBE_EVERY_S = 0.25


class PaceProbe:
    """The machine's pace: the thread CPU time of a fixed workload, timed every PROBE_EVERY_S."""

    MESSAGE = {"ir_bl": 0.32, "ir_br": 0.32, "ir_down": None, "ir_fl": 0.32, "ir_fr": 0.32, "lidar": 1.9,
               "seq": 5, "stamp_ns": 123456789012}

    def __init__(self):
        self.samples: list[tuple[float, float]] = []   # (monotonic s, CPU s of one workload)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _work(self) -> float:
        t = time.thread_time()
        for _ in range(PROBE_ROUNDS):
            json.loads(schemas.canonical_json(self.MESSAGE))
        return time.thread_time() - t

    def _loop(self) -> None:
        while not self._stop.wait(PROBE_EVERY_S):
            self.samples.append((time.monotonic(), self._work()))

    def pace(self, start: float, end: float) -> float:
        during = [cpu for t, cpu in self.samples if start <= t <= end]
        return statistics.median(during) if during else float("nan")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)


def measure(session, hub: Hub, probe: PaceProbe, flags: list[str], args, tmp: Path) -> dict:
    """One schedule: start the stack, measure, profile, stop. Returns the figures and the profiles."""
    robot = args.robot
    spi = tmp / "spi"
    procs: dict[str, subprocess.Popen] = {}
    hub.brain_alive = False
    try:
        procs["sim"] = start(HEXWIRE + ["sim", "--maze", str(args.maze), "--spi-dir", str(spi), "--seed", "0",
                                        "--robot", robot], str(tmp), "sim")
        _wait("the simulator's sockets", lambda: (spi / "spi1.0.sock").exists(), procs)
        procs["edge"] = start(PROFILED + [str(tmp / "edge.prof"), "edge", "--bus", "sim", "--spi-dir", str(spi),
                                          "--robot", robot, "--no-button", "--node-id", "bench-cpu"] + flags,
                              str(tmp), "edge")
        procs["brain"] = start(PROFILED + [str(tmp / "brain.prof"), "brain", "--robot", robot], str(tmp), "brain")
        procs["recorder"] = start(HEXWIRE + ["record", "--out", f"{tmp / 'rec'}{os.sep}", "--robot", robot],
                                  str(tmp), "recorder")
        before = hub.snapshot()["counts"]
        _wait("sensor/ranges and the brain's token",
              lambda: hub.snapshot()["counts"]["sensor/ranges"] > before["sensor/ranges"] and hub.brain_alive, procs)
        session.put(schemas.key("mode_set", robot), schemas.canonical_json(
            {"stamp_ns": time.monotonic_ns(), "seq": 0, "auto": True, "source": "console"}))
        time.sleep(args.warmup_s)
        s0, c0, x0, w0 = hub.snapshot(), per_process(cpu_s, procs), per_process(switches, procs), time.monotonic()
        hub.wait_sim(s0["truth_ns"] + int(args.sim_s * 1e9), args.sim_s * 4 + 30)
        s1, c1, x1, w1 = hub.snapshot(), per_process(cpu_s, procs), per_process(switches, procs), time.monotonic()
        if args.profile_s > 0:
            for name in ("edge", "brain"):
                procs[name].send_signal(signal.SIGUSR1)
            time.sleep(args.profile_s)
            for name in ("edge", "brain"):
                procs[name].send_signal(signal.SIGUSR2)
            _wait("the profiles", lambda: all((tmp / f"{n}.prof").exists() for n in ("edge", "brain")), procs, 20)
        exited = hub.exited
    finally:
        for name in ("brain", "edge", "recorder", "sim"):
            if name in procs:
                stop(procs[name])
    sim_s = (s1["truth_ns"] - s0["truth_ns"]) / 1e9
    counts = s1["counts"] - s0["counts"]
    with hub.lock:
        stats = hub.stats[s0["n_stats"]:s1["n_stats"]]
    poll_hz = {u: sum(m["poll_hz"][u] for m in stats) / max(1, len(stats)) for u in ("sensor", "motor")}
    edge_keys = [k for k in counts if k.split("/")[0] in ("sensor", "motor", "edge") or k == "mode"]
    frames_hz = ((stats[-1]["frames"] - stats[0]["frames"]) / ((stats[-1]["stamp_ns"] - stats[0]["stamp_ns"]) / 1e9)
                 if len(stats) > 1 else 0.0)  # each frame is a message of spi/<unit>/frame
    return {
        "sim_s": sim_s, "wall_s": w1 - w0, "exited": exited, "pace_s": probe.pace(w0, w1),
        "cpu": {n: (c1[n] - c0[n]) / sim_s for n in c0},
        "switches": {n: (x1[n] - x0[n]) / sim_s for n in x0},
        "poll_hz": poll_hz,
        "per_sim_s": {
            "sensor/ranges": counts["sensor/ranges"] / sim_s,
            "spi frames": frames_hz,
            "edge messages (all keys)": sum(counts[k] for k in edge_keys) / sim_s + frames_hz,
            "brain inputs": (s1["brain_inputs"] - s0["brain_inputs"]) / sim_s,
            "brain/decision": counts["brain/decision"] / sim_s,
            "cmd/walk": counts["cmd/walk"] / sim_s,
            "messages to the console": sum(counts[k] for k in counts if k != "brain/stats") / sim_s,
        },
        "profiles": {n: tmp / f"{n}.prof" for n in ("edge", "brain")},
    }


def top(path: Path, sort: str, n: int) -> str:
    out = io.StringIO()
    st = pstats.Stats(str(path), stream=out)
    st.strip_dirs().sort_stats(sort).print_stats(n)
    lines = out.getvalue().splitlines()
    head = next((i for i, line in enumerate(lines) if line.strip().startswith("ncalls")), 0)
    total = next((line.strip() for line in lines if "function calls" in line), "")
    return "\n".join([f"      {total}"] + [f"      {line}" for line in lines[head:] if line.strip()])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim-s", type=float, default=20.0, help="simulated seconds measured per schedule (default 20)")
    ap.add_argument("--warmup-s", type=float, default=6.0, help="seconds before measuring: boot, stand-up (default 6)")
    ap.add_argument("--profile-s", type=float, default=10.0, help="seconds under cProfile after the measurement (default 10)")
    ap.add_argument("--top", type=int, default=10, help="functions per profile (default 10)")
    ap.add_argument("--maze", type=Path, default=MAZE, help=f"maze (default {MAZE.name})")
    ap.add_argument("--robot", default="hex1")
    ap.add_argument("--repeat", type=int, default=1, metavar="N", help="runs per schedule, alternating old and new; "
                    "the figures are medians over them (default 1; this VM's CPU moves by 10-30 %% run to run)")
    ap.add_argument("--new-flags", default="", metavar="FLAGS", help="extra `hexwire edge` flags for the new "
                    "schedule, to try a variant (e.g. \"--sensor-hz 25\")")
    args = ap.parse_args()
    global SCHEDULES
    if args.new_flags:
        SCHEDULES = (SCHEDULES[0], ("new", f"live default with {args.new_flags}", args.new_flags.split()))

    from hexwire.zsession import open_session  # noqa: PLC0415 - after HEXWIRE_ZENOH_PORT is set

    os.environ["HEXWIRE_ZENOH_PORT"] = str(free_port())
    session = open_session()  # the hub the children join
    hub = Hub(session, args.robot)
    probe = PaceProbe()
    runs: dict[str, list] = {name: [] for name, *_ in SCHEDULES}
    try:
        with tempfile.TemporaryDirectory(prefix="hexwire-cpu-") as tmp:
            for rep in range(args.repeat):  # old, new, old, new, ...: both see the machine's moods
                for name, _, flags in SCHEDULES:
                    d = Path(tmp) / f"{name}-{rep}"
                    d.mkdir()
                    r = measure(session, hub, probe, flags, args, d)
                    if rep == 0 and args.profile_s > 0:
                        r["top"] = {(p, sort): top(path, sort, args.top) for p, path in r["profiles"].items()
                                    for sort in ("tottime", "cumulative")}
                    runs[name].append(r)
                    time.sleep(1.0)
    finally:
        probe.stop()
        session.close()
    typical = statistics.median(r["pace_s"] for rs in runs.values() for r in rs)
    results = {name: medians(rs, typical) for name, rs in runs.items()}
    report(results, args)
    new = results["new"]
    ok = new["edge + brain"] <= TARGET_SHARE and new["per_sim_s"]["sensor/ranges"] >= MIN_RANGES_HZ
    return 0 if ok else 1


def medians(rs: list[dict], typical_pace_s: float) -> dict:
    """One schedule's runs as one: the first run's profiles, each figure's median over the runs, and
    edge + brain per run (its median is of the sums, not the sum of the medians), as measured and
    adjusted to `typical_pace_s` (the probe's median over every run)."""
    out = dict(rs[0])
    for part in ("cpu", "switches", "per_sim_s", "poll_hz"):
        out[part] = {k: statistics.median(r[part][k] for r in rs) for k in rs[0][part]}
    out["edge + brain runs"] = [r["cpu"]["edge"] + r["cpu"]["brain"] for r in rs]
    out["edge + brain"] = statistics.median(out["edge + brain runs"])
    out["paces"] = [r["pace_s"] for r in rs]
    out["typical pace"] = typical_pace_s
    out["edge + brain adjusted runs"] = [v * typical_pace_s / r["pace_s"] for v, r in zip(out["edge + brain runs"], rs)]
    out["edge + brain adjusted"] = statistics.median(out["edge + brain adjusted runs"])
    out["runs"] = rs
    out["exited"] = any(r["exited"] for r in rs)
    out["wall_s"] = sum(r["wall_s"] for r in rs)
    return out


def report(results: dict, args) -> None:
    old, new = results["old"], results["new"]
    print(f"live stack in {args.maze.name}, brain driving (auto), {args.sim_s:g} simulated s per schedule "
          f"{'and run, median of ' + str(args.repeat) + ' runs each ' if args.repeat > 1 else ''}"
          f"({old['wall_s']:.1f} / {new['wall_s']:.1f} s wall), {os.cpu_count()} cores")
    for name, label, flags in SCHEDULES:
        print(f"  {name}: {label} ({' '.join(flags) or 'no flags'})"
              + ("; the robot left the maze during it" if results[name]["exited"] else ""))
    print("\n  CPU seconds per simulated second (= share of one core)")
    print(f"  {'process':<24} {'old':>8} {'new':>8} {'new/old':>8}")
    for p in PROCS:
        o, n = old["cpu"][p], new["cpu"][p]
        print(f"  {p:<24} {o:8.4f} {n:8.4f} {n / o if o else float('nan'):8.2f}")
    o, n = old["edge + brain"], new["edge + brain"]
    print(f"  {'edge + brain':<24} {o:8.4f} {n:8.4f} {n / o if o else float('nan'):8.2f}   "
          f"(target <= {TARGET_SHARE:g}: {'met' if n <= TARGET_SHARE else 'MISSED'})")
    if args.repeat > 1:
        for name in ("old", "new"):
            each = " ".join(f"{v:.4f}" for v in results[name]["edge + brain runs"])
            print(f"  {'edge + brain, ' + name + ' runs':<24} {each}")
        # a run that did less work (the brain idle, a unit not answering) shows here, not in a median
        for name in ("old", "new"):
            each = " ".join(f"{r['per_sim_s']['brain inputs']:.0f}/{r['per_sim_s']['spi frames']:.0f}"
                            for r in results[name]["runs"])
            print(f"  {'brain inputs/spi frames, ' + name:<24} {each}")
    o, n = old["edge + brain adjusted"], new["edge + brain adjusted"]
    print(f"  {'edge + brain, at pace':<24} {o:8.4f} {n:8.4f} {n / o if o else float('nan'):8.2f}   "
          f"(each run scaled to the typical pace, {old['typical pace'] * 1000:.2f} ms a probe)")
    for name in ("old", "new"):
        paces = " ".join(f"{v * 1000:.2f}" for v in results[name]["paces"])
        print(f"  {'probe ms, ' + name + ' runs':<24} {paces}")
    print("\n  context switches per simulated second (sleeps and wake-ups, all threads / main thread)")
    print(f"  {'process':<24} {'old':>8} {'new':>8}")
    for p in PROCS:
        print(f"  {p:<24} {old['switches'][p]:8.0f} {new['switches'][p]:8.0f}")
    print("\n  work per simulated second")
    print(f"  {'':<24} {'old':>8} {'new':>8}")
    for unit in ("sensor", "motor"):
        print(f"  {'polls, ' + unit + ' unit':<24} {old['poll_hz'][unit]:8.1f} {new['poll_hz'][unit]:8.1f}")
    for k in new["per_sim_s"]:
        print(f"  {k:<24} {old['per_sim_s'][k]:8.1f} {new['per_sim_s'][k]:8.1f}")
    ranges = new["per_sim_s"]["sensor/ranges"]
    print(f"  (sensor/ranges >= {MIN_RANGES_HZ:g} Hz: {'met' if ranges >= MIN_RANGES_HZ else 'MISSED'})")
    for name, *_ in SCHEDULES if args.profile_s > 0 else ():
        for proc in ("edge", "brain"):
            for sort in ("tottime", "cumulative"):
                print(f"\n  {name} schedule, {proc}: top {args.top} by {sort} over {args.profile_s:g} s (cProfile)")
                print(results[name]["top"][(proc, sort)])


if __name__ == "__main__":
    sys.exit(main())
