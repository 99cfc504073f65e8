"""The stack as it runs with the brain on the Pi, as real processes, for the Pi's benchmarks and its
test (bench/bench_memory.py, bench/bench_pi_quota.py, tests/test_pi_quota.py): the world
(`hexwire sim`, never throttled) and the Pi's three processes, `hexwire record`, `hexwire edge --bus
sim` and `hexwire brain`, each optionally held to a Pi 3 core by a cgroup (v1) cpu quota of its own;
an observer session in this process that switches the robot to auto, watches it leave the maze and
notes every seq the edge and the brain published; each process's memory (RSS, PSS, USS, and the pages of the Pi's
three counted once, as the Pi holds them).

Each stack has its own loopback hub (HEXWIRE_ZENOH_PORT) and SPI folder, so two run side by side."""

from __future__ import annotations

import collections
import json
import os
import re
import shlex
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hexwire import schemas
from hexwire.record.recording import load
from hexwire.zsession import open_session

import children  # bench/children.py: the live benchmarks' child processes

PI_PROCESSES = ("recorder", "edge", "brain")   # started in this order: the recorder sees the edge's first message
HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
CGROUP_CPU = Path("/sys/fs/cgroup/cpu")        # cgroup v1, the cpu controller
PI_PERIOD_US, PI_QUOTA_US = 8000, 1000         # about a Pi 3 core: 1 ms of CPU per 8 ms (issue 26)
EDGE_KEYS = ("sensor/ranges", "sensor/corridor", "motor/status", "motor/debug", "mode", "edge/stats",
             "spi/sensor/frame", "spi/motor/frame")
BRAIN_KEYS = ("brain/decision", "brain/regulation", "brain/stats", "cmd/walk", "cmd/servo_speed")
PI_KEYS = EDGE_KEYS + BRAIN_KEYS               # each numbered by its publisher from seq 0
PAGE = os.sysconf("SC_PAGE_SIZE")


class StackError(RuntimeError):
    """The stack could not be run as asked; the message says why (a process that exited, its log)."""


# ---- the cgroups of the quota ------------------------------------------------------------------

class CpuQuota:
    """One cgroup v1 cpu group per process under /sys/fs/cgroup/cpu/<name>/, each with its own quota
    (cfs_quota_us per cfs_period_us). A process joins its group before it executes hexwire (`sh -c
    'echo $$ > cgroup.procs; exec ...'`), so its start-up and every thread it makes are held too."""

    def __init__(self, name: str, members: tuple[str, ...], period_us: int = PI_PERIOD_US, quota_us: int = PI_QUOTA_US):
        self.period_us, self.quota_us = period_us, quota_us
        self.root = CGROUP_CPU / name
        why = cgroup_unavailable()
        if why:
            raise StackError(why)
        self.groups = {}
        try:
            self.root.mkdir(exist_ok=True)
            for m in members:
                g = self.root / m
                g.mkdir(exist_ok=True)
                (g / "cpu.cfs_period_us").write_text(str(period_us))
                (g / "cpu.cfs_quota_us").write_text(str(quota_us))
                self.groups[m] = g
        except OSError as exc:
            self.remove()
            raise StackError(f"cannot make the cpu cgroup {self.root}: {exc} (root and a writable cgroup v1 cpu "
                             f"hierarchy are needed)") from None

    def wrap(self, member: str, argv: list[str]) -> list[str]:
        procs = self.groups[member] / "cgroup.procs"
        return ["sh", "-c", f"echo $$ > {shlex.quote(str(procs))} && exec {shlex.join(argv)}"]

    def stat(self, member: str) -> dict[str, int]:
        """cpu.stat: nr_periods, nr_throttled, throttled_time (ns)."""
        out = {}
        for line in (self.groups[member] / "cpu.stat").read_text().splitlines():
            k, v = line.split()
            out[k] = int(v)
        return out

    def holds(self, member: str, pid: int) -> bool:
        return str(pid) in (self.groups[member] / "cgroup.procs").read_text().split()

    def remove(self) -> None:
        """The groups, once their processes have ended (a group with a process in it cannot go)."""
        for g in [*getattr(self, "groups", {}).values(), self.root]:
            for _ in range(50):
                try:
                    g.rmdir()
                    break
                except FileNotFoundError:
                    break
                except OSError:
                    time.sleep(0.1)


def cgroup_unavailable() -> str | None:
    """Why a cpu quota cannot be set here, or None."""
    if not (CGROUP_CPU / "cpu.cfs_quota_us").is_file():
        return (f"no cgroup v1 cpu controller at {CGROUP_CPU} (cpu.cfs_quota_us missing): the Pi's cpu quota cannot be "
                f"set on this machine")
    if not os.access(CGROUP_CPU, os.W_OK):
        return f"{CGROUP_CPU} is not writable (uid {os.getuid()}): the Pi's cpu quota needs root"
    return None


# ---- memory ------------------------------------------------------------------------------------

def smaps_rollup(pid: int) -> dict[str, int]:
    """Rss, Pss and Uss (private clean + private dirty) of a process, in bytes."""
    kb = {}
    with open(f"/proc/{pid}/smaps_rollup") as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 3 and parts[2] == "kB":
                kb[parts[0].rstrip(":")] = int(parts[1]) * 1024
    return {"rss": kb["Rss"], "pss": kb["Pss"], "uss": kb["Private_Clean"] + kb["Private_Dirty"]}


def resident_frames(pid: int) -> np.ndarray:
    """The physical page frames a process has resident (/proc/<pid>/pagemap, only the mappings with
    resident pages; root reads the frame numbers). The union over several processes is the memory
    they hold together, each shared page once, whoever else on the machine maps it too."""
    ranges, lo, hi = [], 0, 0
    with open(f"/proc/{pid}/smaps") as smaps:
        for line in smaps:
            if re.match(r"^[0-9a-f]+-[0-9a-f]+ ", line):
                lo, hi = (int(x, 16) for x in line.split()[0].split("-"))
            elif line.startswith("Rss:") and int(line.split()[1]) > 0 and lo < 1 << 47:  # not [vsyscall]
                ranges.append((lo, hi))
    parts = []
    with open(f"/proc/{pid}/pagemap", "rb") as pagemap:
        for lo, hi in ranges:
            pagemap.seek(lo // PAGE * 8)
            entries = np.frombuffer(pagemap.read((hi - lo) // PAGE * 8), dtype="<u8")
            parts.append(entries[(entries >> np.uint64(63)) == 1] & np.uint64((1 << 55) - 1))
    frames = np.unique(np.concatenate(parts)) if parts else np.zeros(0, dtype="<u8")
    if len(frames) and not frames.any():
        raise PermissionError(f"/proc/{pid}/pagemap gives no frame numbers: reading them needs root (CAP_SYS_ADMIN)")
    return frames


def mapped_packages(pid: int) -> set[str]:
    """The site-packages folders (numpy, foxglove, zstandard, rpds, ...) of whose files a process
    has some mapped: the compiled parts of what it imported (pure Python modules leave no trace)."""
    with open(f"/proc/{pid}/maps") as f:
        return {m.group(1) for line in f if (m := re.search(r"/site-packages/([^/]+)/", line))}


def memory(pids: dict[str, int]) -> dict:
    """Per process its smaps_rollup figures; for all of them together the sums and the distinct
    resident pages (`together`, bytes)."""
    each = {n: smaps_rollup(p) for n, p in pids.items()}
    union = np.unique(np.concatenate([resident_frames(p) for p in pids.values()]))
    sums = {k: sum(m[k] for m in each.values()) for k in ("rss", "pss", "uss")}
    return {"each": each, "sum": sums, "together": len(union) * PAGE}


# ---- the observer ------------------------------------------------------------------------------

class Observer:
    """A session on the stack's hub: every seq the edge and the brain published by key, the ranges' stamps, the
    simulator's time when the edge's mode first said auto and when the robot was out."""

    def __init__(self, session, robot: str):
        self.session, self.robot = session, robot
        self.lock = threading.Lock()
        self.seqs: dict[str, set[int]] = collections.defaultdict(set)
        self.ranges_stamps: list[int] = []
        self.truth_ns = 0
        self.auto_truth_ns: int | None = None
        self.exit_truth_ns: int | None = None
        self.collisions = 0
        self.alive: set[str] = set()
        self._prefix = f"hex/{robot}/"
        self._subs = [session.declare_subscriber(f"hex/{robot}/**", self._on),
                      session.liveliness().declare_subscriber(f"hex/{robot}/alive/**", self._on_alive, history=True)]

    def _on_alive(self, sample) -> None:
        role = str(sample.key_expr)[len(self._prefix):].split("/")[1]
        with self.lock:
            if str(sample.kind).endswith("PUT"):
                self.alive.add(role)
            else:
                self.alive.discard(role)

    def _on(self, sample) -> None:
        key = str(sample.key_expr)[len(self._prefix):]
        if key not in PI_KEYS and key != "sim/truth":
            return
        m = json.loads(sample.payload.to_bytes())
        with self.lock:
            if key == "sim/truth":
                self.truth_ns = m["stamp_ns"]
                self.collisions = m["collisions"]
                if m["exited"] and self.exit_truth_ns is None:
                    self.exit_truth_ns = m["stamp_ns"]
                return
            self.seqs[key].add(m["seq"])
            if key == "sensor/ranges":
                self.ranges_stamps.append(m["stamp_ns"])
            elif key == "mode" and m["auto"] and self.auto_truth_ns is None:
                self.auto_truth_ns = self.truth_ns

    def ranges_hz(self, since_ns: int = 0) -> float:
        """sensor/ranges a second by the edge's own stamps, from since_ns (its clock) on."""
        with self.lock:
            s = [t for t in self.ranges_stamps if t >= since_ns]
        return (len(s) - 1) / ((s[-1] - s[0]) / 1e9) if len(s) > 1 and s[-1] > s[0] else 0.0

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


# ---- one stack ---------------------------------------------------------------------------------

@dataclass
class StackRun:
    name: str
    throttled: bool
    work: Path
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)
    observer: Observer | None = None
    session: object = None
    quota: CpuQuota | None = None
    auto_wall: float | None = None
    auto_edge_ns: int | None = None
    throttle: dict | None = None  # each Pi process's cpu.stat when the robot was out (throttled runs)

    @property
    def pi_pids(self) -> dict[str, int]:
        return {n: self.procs[n].pid for n in PI_PROCESSES}


def _tail(p: subprocess.Popen) -> str:
    try:
        return "".join(Path(p.log_path).read_text(errors="replace").splitlines(True)[-12:])
    except OSError:
        return ""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(name: str, maze: Path, seed: int, work: Path, throttled: bool, robot: str = "hex1") -> StackRun:
    """The world, the observer's session (the hub), then recorder, edge and brain, each in its own
    cgroup when throttled. Returns once the ranges flow and recorder, edge and brain are alive."""
    work.mkdir(parents=True, exist_ok=True)
    run = StackRun(name, throttled, work)
    port = free_port()
    env = dict(os.environ, HEXWIRE_ZENOH_PORT=str(port), PYTHONUNBUFFERED="1")
    saved = os.environ.get("HEXWIRE_ZENOH_PORT")
    os.environ["HEXWIRE_ZENOH_PORT"] = str(port)
    try:
        run.session = open_session()  # binds the hub: every child joins it
    finally:
        if saved is None:
            os.environ.pop("HEXWIRE_ZENOH_PORT")
        else:
            os.environ["HEXWIRE_ZENOH_PORT"] = saved
    run.observer = Observer(run.session, robot)
    spi = work / "spi"
    try:
        if throttled:
            run.quota = CpuQuota(f"hexwire-pi-{os.getpid()}-{name}", PI_PROCESSES)
        run.procs["sim"] = children.start(HEXWIRE + ["sim", "--maze", str(maze), "--seed", str(seed), "--spi-dir",
                                                     str(spi), "--robot", robot, "--summary",
                                                     str(work / "sim-summary.json")], work, "sim", env)
        _wait(run, "the simulator's sockets", lambda: (spi / "spi1.0.sock").exists())
        argv = {"recorder": HEXWIRE + ["record", "--out", f"{work / 'rec'}{os.sep}", "--robot", robot,
                                       "--keys", f"hex/{robot}/**"],
                "edge": HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", str(spi), "--robot", robot, "--no-button",
                                   "--node-id", f"pi-{name}"],
                "brain": HEXWIRE + ["brain", "--robot", robot]}
        (work / "rec").mkdir(exist_ok=True)
        for n in PI_PROCESSES:
            cmd = run.quota.wrap(n, argv[n]) if run.quota else argv[n]
            run.procs[n] = children.start(cmd, work, n, env)
            if n == "recorder":  # alive once subscribed: then it sees the edge's first message
                _wait(run, "the recorder's liveliness token", lambda: "recorder" in run.observer.alive, 120)
        _wait(run, "the edge's and the brain's tokens and sensor/ranges",
              lambda: {"edge", "brain"} <= run.observer.alive and run.observer.seqs["sensor/ranges"], 120)
        if run.quota:
            for n in PI_PROCESSES:
                if not run.quota.holds(n, run.procs[n].pid):
                    raise StackError(f"{name}: the {n} (pid {run.procs[n].pid}) is not in its cgroup {run.quota.groups[n]}")
    except BaseException:
        stop(run)
        raise
    return run


def switch_to_auto(run: StackRun, robot: str = "hex1") -> None:
    run.auto_wall = time.monotonic()
    run.auto_edge_ns = time.monotonic_ns()  # the edge stamps with CLOCK_MONOTONIC too (edge/clock.py)
    run.session.put(schemas.key("mode_set", robot), schemas.canonical_json(
        {"stamp_ns": time.monotonic_ns(), "seq": 0, "auto": True, "source": "console"}))


def _wait(run: StackRun, what: str, ready, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not ready():
        for n, p in run.procs.items():
            if p.poll() is not None:
                raise StackError(f"{run.name}: the {n} exited ({p.returncode}) while waiting for {what}; "
                                 f"{p.log_path}:\n{_tail(p)}")
        if time.monotonic() > end:
            raise StackError(f"{run.name}: {what} did not come within {timeout_s:g} s")
        time.sleep(0.05)


def wait_exit(run: StackRun, timeout_s: float) -> None:
    """Until the robot is out of the maze (the simulator's last sim/truth), or StackError."""
    _wait(run, "the robot's exit", lambda: run.observer.exit_truth_ns is not None and run.procs["sim"].poll() is not None
          or (run.procs["sim"].poll() is not None and run.procs["sim"].returncode != 0), timeout_s)
    if run.procs["sim"].returncode != 0:
        raise StackError(f"{run.name}: the simulator exited with {run.procs['sim'].returncode}:\n{_tail(run.procs['sim'])}")


def stop(run: StackRun) -> None:
    """Brain, edge, then the recorder (so it has the edge's last messages), then the world; the
    cgroups after."""
    for n in ("brain", "edge", "recorder", "sim"):
        p = run.procs.get(n)
        if p is None:
            continue
        if n == "recorder" and "edge" in run.procs:
            time.sleep(1.0)  # the edge's last samples in flight reach the recorder first
        children.stop(p, grace_s=30)
    if run.observer is not None:
        run.observer.close()
    if run.session is not None:
        run.session.close()
        run.session = None
    if run.quota is not None:
        run.quota.remove()


def summary(run: StackRun) -> dict:
    """The run's figures: exit time (simulated s from the mode's switch to auto), ranges Hz from
    then on, collisions, the throttle counts of each Pi process."""
    sim = json.loads((run.work / "sim-summary.json").read_text())
    obs = run.observer
    out = {"exited": sim["exited"], "collisions": sim["collisions"], "sim_time_s": sim["sim_time_s"],
           "exit_s": (obs.exit_truth_ns - obs.auto_truth_ns) / 1e9 if obs.exit_truth_ns and obs.auto_truth_ns else None,
           "ranges_hz": obs.ranges_hz(run.auto_edge_ns or 0)}
    if run.throttle is not None:
        out["throttled"] = run.throttle
    return out


def recorder_loss(run: StackRun) -> dict[str, dict]:
    """Per key the edge and the brain published: how many messages (seq 0 to the highest the
    observer saw or the recording holds) and which of them the recording lacks."""
    files = sorted((run.work / "rec").glob("*.mcap"))
    if not files:
        raise StackError(f"{run.name}: the recorder wrote no file in {run.work / 'rec'}:\n{_tail(run.procs['recorder'])}")
    prefix = f"hex/{run.observer.robot}/"
    recorded: dict[str, set[int]] = collections.defaultdict(set)
    for f in files:
        for r in load(str(f)).records:
            key = r.key[len(prefix):]
            if key in PI_KEYS and r.message is not None:
                recorded[key].add(r.message["seq"])
    out = {}
    for key in PI_KEYS:
        seen = run.observer.seqs[key] | recorded[key]
        if not seen:
            continue
        published = set(range(max(seen) + 1))  # the edge counts each key's seq from 0
        out[key] = {"published": len(published), "recorded": len(recorded[key] & published),
                    "missing": sorted(published - recorded[key])[:20]}
    return out


# ---- the Pi's quota, side by side --------------------------------------------------------------

def side_by_side(maze: Path, seed: int, work: Path, timeout_s: float = 300.0, memory_every_s: float = 5.0) -> dict:
    """The same maze and seed twice at once, each stack on its own hub and SPI folder: the Pi's
    processes unthrottled, and held to the Pi's quota (the world unthrottled in both). Both switch
    to auto together; returns each stack's summary and recorder loss, and the throttled Pi
    processes' memory sampled during the run (its peak)."""
    runs: dict[str, StackRun] = {}
    peak: dict | None = None
    try:
        runs["unthrottled"] = start("free", maze, seed, work / "unthrottled", throttled=False)
        runs["throttled"] = start("pi", maze, seed, work / "throttled", throttled=True)
        for r in runs.values():
            switch_to_auto(r)
        end = time.monotonic() + timeout_s
        next_sample = time.monotonic() + 2.0
        while not all(r.procs["sim"].poll() is not None for r in runs.values()):
            if time.monotonic() > end:
                raise StackError(f"the robots did not both leave {maze.name} within {timeout_s:g} s: "
                                 + ", ".join(f"{n} at {r.observer.truth_ns / 1e9:.1f} simulated s"
                                             for n, r in runs.items()))
            for n, r in runs.items():
                for pn in PI_PROCESSES:
                    if r.procs[pn].poll() is not None:
                        raise StackError(f"{n}: the {pn} exited ({r.procs[pn].returncode}) during the run; "
                                         f"{r.procs[pn].log_path}:\n{_tail(r.procs[pn])}")
            if time.monotonic() >= next_sample and runs["throttled"].procs["sim"].poll() is None:
                m = memory(runs["throttled"].pi_pids)
                m["mapped"] = {n: sorted(mapped_packages(p)) for n, p in runs["throttled"].pi_pids.items()}
                if peak is None or m["together"] > peak["together"]:
                    peak = m
                next_sample = time.monotonic() + memory_every_s
            time.sleep(0.1)
        for r in runs.values():
            wait_exit(r, 30)
        runs["throttled"].throttle = {n: runs["throttled"].quota.stat(n) for n in PI_PROCESSES}
    finally:
        for r in runs.values():
            stop(r)
    out = {n: summary(r) for n, r in runs.items()}
    for n, r in runs.items():
        out[n]["recorder"] = recorder_loss(r)
    out["memory"] = peak
    out["ratio"] = (out["throttled"]["exit_s"] / out["unthrottled"]["exit_s"]
                    if out["throttled"]["exit_s"] and out["unthrottled"]["exit_s"] else None)
    return out


def report(result: dict) -> str:
    """The side-by-side figures as lines to print."""
    lines = [f"  {'':<12} {'exit s':>8} {'ranges Hz':>10} {'collisions':>11} {'recorder lost':>14}"]
    for n in ("unthrottled", "throttled"):
        r = result[n]
        lost = sum(k["published"] - k["recorded"] for k in r["recorder"].values())
        pub = sum(k["published"] for k in r["recorder"].values())
        lines.append(f"  {n:<12} {r['exit_s'] if r['exit_s'] is not None else float('nan'):8.2f} {r['ranges_hz']:10.1f} "
                     f"{r['collisions']:11d} {lost:>6d} of {pub:<6d}")
    lines.append(f"  exit time throttled / unthrottled: {result['ratio']:.3f}" if result["ratio"] else
                 "  exit time ratio: n/a (a robot did not leave)")
    for n, st in result["throttled"]["throttled"].items():
        lines.append(f"  {n:<9} throttled {st['nr_throttled']:5d} of {st['nr_periods']:6d} periods, "
                     f"{st['throttled_time'] / 1e9:6.2f} s held")
    m = result["memory"]
    if m:
        each = ", ".join(f"{n} {v['rss'] / 2**20:.0f}/{v['pss'] / 2**20:.0f}/{v['uss'] / 2**20:.0f}"
                         for n, v in m["each"].items())
        lines.append(f"  memory under the quota (RSS/PSS/USS MB): {each}; together {m['together'] / 2**20:.1f} MB")
    return "\n".join(lines)
