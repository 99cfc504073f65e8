"""`hexwire run`: the simulated robot with everything around it, as child processes: the simulator
(private SPI socket folder), the edge on its virtual bus, the brain, the recorder and the ops
console. This process opens the zenoh hub first (the others join it), waits until each child is
up, prints the console's address on stdout, and stops them all in order on Ctrl-C or SIGTERM.
A robot's simulator ending with 0 (the robot left the maze) ends that robot's run only: its brain
and edge stop, the stack stays up, and the console's page can ask for a new run over the control
socket (robots.py, console/runcontrol.py). Any other child that dies is reported with its exit
code and the rest are stopped; so is a child that
stops answering (no sign of work for STALL_S: the simulator's truth, the edge's statistics and
ranges, the brain's answer to a params query, the recorder's status file, the console's HTTP
answer). The children's temporary folder lives under a per-user parent folder with a lock held
for the run's lifetime; each start removes the folders whose run is gone (killed -9)."""

from __future__ import annotations

import argparse
import collections
import fcntl
import json
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from hexwire import schemas
from hexwire.ops.console.runcontrol import RunControlServer
from hexwire.ops.run.robots import RobotRuns
from hexwire.sim.firmware import host_lib_dir
from hexwire.maze import MAZES_DIR, MazeError
from hexwire.maze import load as load_maze
from hexwire.sim.options import (DEFAULT_FIRMWARE, FIRMWARES, OptionError, add_world_arguments, missing_elfs,
                                 world_options)
from hexwire.stopflag import StopFlag
from hexwire.usage import fail
from hexwire.zsession import hub_endpoint, open_session

REPO = Path(__file__).resolve().parents[2]  # the checkout (ops-console/run/ -> .)
DEFAULT_MAZE = MAZES_DIR / "training.maze"
# a checkout's recordings/live/; an installed hexwire (no recordings/ beside its packages) records
# under the current directory, as `hexwire record` does
DEFAULT_RECORD_DIR = REPO / "recordings" / "live" if (REPO / "recordings").is_dir() else Path("recordings", "live")
HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
START_TIMEOUT_S = 40.0
STOP_TIMEOUT_S = 10.0
# The console first (it sends a stop), the edge while the simulator still answers its stop, the
# recorder after the last messages, the simulator last.
STOP_ORDER = ("console", "brain", "edge", "recorder", "sim")
MAX_ROBOTS = 8       # --robots N: hex1..hexN, each its own simulator, edge and brain
STALL_S = 5.0        # a child showing no sign of work for this long has stopped answering
PROBE_EVERY_S = 1.0  # how often the brain, the console and the recorder are asked
SIGNS = {  # what counts as a sign of work, per child
    "sim": "no sim/truth published",
    "edge": "no edge/stats nor sensor ranges published",
    "brain": "no answer to a params/brain query",
    "recorder": "its status file not rewritten",
    "console": "no answer to GET /api/state",
}


class ChildDied(RuntimeError):
    def __init__(self, child: Child):
        self.child = child
        super().__init__(f"the {child.name} exited with code {child.proc.returncode}")


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent dies, so no robot outlives `hexwire run`."""
    try:
        import ctypes  # noqa: PLC0415

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class Child:
    """One child process; its output lines go to our stderr prefixed with its name, the last ones are kept."""

    def __init__(self, name: str, argv: list[str], log=sys.stderr, on_line=None):
        self.name = name
        self.argv = argv
        self.tail: collections.deque[str] = collections.deque(maxlen=15)
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, bufsize=1, env=env, start_new_session=True,
                                     preexec_fn=_die_with_parent)
        self._log = log
        self._on_line = on_line
        self._reader = threading.Thread(target=self._read, name=f"run-{name}", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            line = line.rstrip("\n")
            self.tail.append(line)
            print(f"[{self.name}] {line}", file=self._log, flush=True)
            if self._on_line:
                self._on_line(line)

    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        if self.running():
            self.proc.send_signal(signal.SIGTERM)
            self.proc.send_signal(signal.SIGCONT)  # a stopped (SIGSTOP) child handles its SIGTERM too
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                print(f"hexwire run: the {self.name} did not stop within {timeout_s:g} s of SIGTERM; killed it",
                      file=self._log, flush=True)
                self.proc.kill()
                self.proc.wait()
        self._reader.join(2)
        return self.proc.returncode

    def last_words(self) -> str:
        return "\n".join(f"    {line}" for line in self.tail) or "    (no output)"

    def state(self) -> str | None:
        """The kernel's word for the process (running, sleeping, stopped, ...), if it can be read."""
        try:
            with open(f"/proc/{self.proc.pid}/stat") as f:
                code = f.read().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            return None
        return {"R": "running", "S": "sleeping", "D": "in uninterruptible wait", "T": "stopped (SIGSTOP)",
                "t": "stopped by a tracer", "Z": "a zombie"}.get(code, code)


@dataclass(frozen=True)
class Stall:
    child: Child
    silent_s: float


@dataclass(frozen=True)
class NewRun:
    """A new run of this robot, asked from the console's page (the control socket)."""
    robot: str


class Heartbeats:
    """When each child last showed that it works. Callers report signs (beat); stalled() names the
    children silent for longer than the bound."""

    def __init__(self, clock=time.monotonic):
        self._clock = clock
        self._seen: dict[str, float] = {}
        self._lock = threading.Lock()

    def beat(self, name: str, age_s: float = 0.0) -> None:
        """A sign of work from `name`, shown age_s ago (ignored while `name` is not expected)."""
        with self._lock:
            if name in self._seen:
                self._seen[name] = max(self._seen[name], self._clock() - age_s)

    def forget(self, names) -> None:
        """These children are no longer expected to show signs (their robot's run is over)."""
        with self._lock:
            for n in names:
                self._seen.pop(n, None)

    def start(self, names) -> None:
        """From now on, these children are expected to show signs (each gets a first one now)."""
        now = self._clock()
        with self._lock:
            for n in names:
                self._seen[n] = now

    def now(self) -> float:
        return self._clock()

    def names(self) -> list[str]:
        with self._lock:
            return list(self._seen)

    def stalled(self, bound_s: float) -> list[tuple[str, float]]:
        now = self._clock()
        with self._lock:
            return sorted(((n, now - t) for n, t in self._seen.items() if now - t > bound_s), key=lambda x: -x[1])


class Probe:
    """Asks one child every `every_s` whether it answers, in a thread of its own so a hanging answer
    holds up nothing else. ask() -> True (a heartbeat now), a float (one that many seconds ago) or
    False/None (none)."""

    def __init__(self, name: str, ask, beats: Heartbeats, every_s: float = PROBE_EVERY_S):
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(name, ask, beats, every_s), name=f"probe-{name}",
                                        daemon=True)
        self._thread.start()

    def _run(self, name, ask, beats, every_s) -> None:
        while not self._stop.is_set():
            try:
                answered = ask()
            except Exception:  # a probe that fails is no answer
                answered = False
            if answered is True:
                beats.beat(name)
            elif isinstance(answered, float):
                beats.beat(name, answered)
            self._stop.wait(every_s)

    def close(self) -> None:
        self._stop.set()


class Supervisor:
    """Children by name; waits for readiness while watching for deaths; stops in order."""

    def __init__(self, log=sys.stderr):
        self.children: dict[str, Child] = {}
        self.ended: dict[str, int] = {}    # children stopped or ended while the stack stays up: exit codes
        self.requests: queue.SimpleQueue = queue.SimpleQueue()   # NewRun from the control socket
        self.log = log
        self.stopping = StopFlag()  # set by the signal handlers

    def start(self, name: str, argv: list[str], on_line=None) -> Child:
        child = self.children[name] = Child(name, argv, self.log, on_line)
        return child

    def dead(self) -> Child | None:
        return next((c for c in self.children.values() if not c.running()), None)

    def wait(self, ready, what: str, timeout_s: float = START_TIMEOUT_S) -> bool:
        """Wait until ready() is true. False when asked to stop; raises ChildDied or TimeoutError."""
        deadline = time.monotonic() + timeout_s
        while not ready():
            if self.stopping.is_set():
                return False
            child = self.dead()
            if child is not None:
                raise ChildDied(child)
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} did not happen within {timeout_s:g} s")
            time.sleep(0.05)
        return True

    def retire(self, names) -> dict[str, int]:
        """Stops these children in this order and keeps their exit codes; the rest go on."""
        codes = {}
        for n in names:
            child = self.children.pop(n, None)
            if child is not None:
                codes[n] = self.ended[n] = child.stop()
        return codes

    def watch(self, beats: Heartbeats | None = None, stall_s: float = STALL_S) -> Child | Stall | NewRun | None:
        """Block until asked to stop (None), a child exits (that child), one has shown no sign of
        work in `beats` for more than stall_s (a Stall) or a new run is asked (NewRun). When this
        process itself was held up (Ctrl-Z, a starved machine), the children get a fresh start
        rather than the blame."""
        last = beats.now() if beats else 0.0
        while not self.stopping.wait(0.1):
            child = self.dead()
            if child is not None:
                return child
            try:
                return self.requests.get_nowait()
            except queue.Empty:
                pass
            if beats is None:
                continue
            now = beats.now()
            if now - last > 1.0:  # this loop runs every 0.1 s: we were not running
                beats.start(beats.names())
            last = now
            for name, silent in beats.stalled(stall_s):
                if name in self.children:
                    return Stall(self.children[name], silent)
        return None

    def stop_all(self, order=STOP_ORDER) -> dict[str, int]:
        names = [n for n in order if n in self.children] + [n for n in self.children if n not in order]
        for n in names:  # a stopped (SIGSTOP) child resumes first: the edge's last stop needs the simulator
            if self.children[n].running():
                self.children[n].proc.send_signal(signal.SIGCONT)
        return {n: self.children[n].stop() for n in names}


def _port_free(port: int) -> bool:
    """Nothing listens on the port. SO_REUSEADDR as every server sets it: a connection of a run
    that just ended, lingering in TIME-WAIT, does not keep the next run from binding."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


class _Watch:
    """This process's zenoh session (the hub): which roles hold liveliness tokens, whether truth flows."""

    def __init__(self, session, robot: str, beats: Heartbeats | None = None, suffix: str = ""):
        self.roles: dict[str, set[str]] = collections.defaultdict(set)
        self.truth = threading.Event()
        self.ranges = threading.Event()
        self._lock = threading.Lock()
        self._beats = beats or Heartbeats()
        live = session.liveliness()
        self._subs = [
            live.declare_subscriber(schemas.key("alive", robot, role="*", id="*"), self._on_alive, history=True),
            session.declare_subscriber(schemas.key("sim_truth", robot), lambda _s: self._sign(self.truth, "sim" + suffix)),
            session.declare_subscriber(schemas.key("sensor_ranges", robot), lambda _s: self._sign(self.ranges, "edge" + suffix)),
            session.declare_subscriber(schemas.key("edge_stats", robot), lambda _s: self._beats.beat("edge" + suffix)),
        ]

    def _sign(self, event: threading.Event, name: str) -> None:
        event.set()
        self._beats.beat(name)

    def _on_alive(self, sample) -> None:
        import zenoh  # noqa: PLC0415

        parts = str(sample.key_expr).split("/")
        with self._lock:
            (self.roles[parts[3]].add if sample.kind == zenoh.SampleKind.PUT else self.roles[parts[3]].discard)(parts[4])

    def alive(self, role: str) -> bool:
        with self._lock:
            return bool(self.roles.get(role))

    def ids(self, role: str) -> set[str]:
        with self._lock:
            return set(self.roles.get(role, ()))

    def fresh(self) -> None:
        """A new run: truth and ranges are to come again."""
        self.truth.clear()
        self.ranges.clear()

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


def _console_answers(port: int) -> bool:
    import urllib.request  # noqa: PLC0415

    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=1) as r:
            return r.status == 200
    except OSError:
        return False


def _brain_answers(session, robot: str) -> bool:
    return any(reply.ok is not None for reply in session.get(schemas.key("params_brain", robot), timeout=1.0))


def _brain_params(session, robot: str, timeout_s: float = 5.0) -> str | None:
    """The brain's parameters in force (its params/brain answer), asked until it answers. The
    recorder's own query comes from a session opened a moment before, whose first get goes out
    before the brain's queryable is known to it and finds nothing: so `hexwire run` asks, from its
    hub that knows the brain, and gives the answer to the recorder as --meta brain_params=..."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for reply in session.get(schemas.key("params_brain", robot), timeout=1.0):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes().decode("utf-8", "replace")
        time.sleep(0.1)
    return None


def _status_age(path: Path) -> float | None:
    """How long ago the recorder last rewrote its status file (None: not yet)."""
    try:
        return max(0.0, time.time() - path.stat().st_mtime)
    except OSError:
        return None


def run_dirs_parent() -> Path:
    """Where every `hexwire run` of this user keeps its temporary folder."""
    return Path(tempfile.gettempdir()) / f"hexwire-run-{os.getuid()}"


LOCK_NAME = "owner.lock"


class RunDir:
    """This run's temporary folder (SPI sockets, the simulator's summary, the recorder's status),
    `run-*` under run_dirs_parent(), holding an exclusive lock on its owner.lock for as long as this
    process lives: the kernel drops the lock when it dies, however it dies."""

    def __init__(self, parent: Path | None = None):
        parent = parent or run_dirs_parent()
        parent.mkdir(mode=0o700, exist_ok=True)
        self.removed = clean_stale_run_dirs(parent)
        self.path = Path(tempfile.mkdtemp(prefix="run-", dir=parent))
        self._lock = open(self.path / LOCK_NAME, "w")
        fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        self._lock.write(f"{os.getpid()}\n")
        self._lock.flush()

    def close(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)
        self._lock.close()


def clean_stale_run_dirs(parent: Path, young_s: float = 60.0) -> list[Path]:
    """Removes the folders of runs that are gone (their lock is free); keeps live ones, and folders
    younger than young_s without a lock file yet (a run starting this very moment)."""
    removed = []
    for d in sorted(parent.glob("run-*")):
        lock_file = d / LOCK_NAME
        try:
            if not lock_file.exists():
                if time.time() - d.stat().st_mtime < young_s:
                    continue
            else:
                with open(lock_file, "a") as f:
                    try:
                        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    except BlockingIOError:
                        continue  # its run is alive
        except OSError:
            continue
        shutil.rmtree(d, ignore_errors=True)
        removed.append(d)
    return removed


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="the simulated robot with edge, brain, recorder and ops console (the main job)",
                       description="Starts the simulator, the edge on its virtual SPI bus, the brain, the recorder "
                       "and the ops console; prints the console's address; Ctrl-C or SIGTERM stops them all.")
    p.add_argument("--maze", default=None, metavar="FILE", help=f"maze file (default {DEFAULT_MAZE})")
    p.add_argument("--robot", default="hex1", metavar="ID", help="robot id (default hex1)")
    p.add_argument("--robots", type=int, default=1, metavar="N", help=f"simulated robots hex1..hexN (1..{MAX_ROBOTS}), "
                   "each its own simulator, edge and brain, with one recorder and one console (default 1)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="simulator seed (default 0)")
    p.add_argument("--firmware", choices=FIRMWARES, default=DEFAULT_FIRMWARE,
                   help="the units' firmware in the simulator, passed to `hexwire sim --firmware`: host (its host "
                   "build, build/host/*.so) or avr (build/firmware/{sensor,motor}.elf under simavr) (default host)")
    add_world_arguments(p)  # passed to `hexwire sim`
    p.add_argument("--port", type=int, default=8470, metavar="N", help="the console's HTTP port (default 8470)")
    p.add_argument("--record-dir", default=None, metavar="DIR",
                   help=f"where the recorder writes its MCAP files (default {DEFAULT_RECORD_DIR})")
    p.set_defaults(run=run)




def run(args) -> int:

    maze = Path(args.maze) if args.maze else DEFAULT_MAZE
    if not maze.is_file():
        return fail("run", f"maze file {maze} does not exist" + ("" if args.maze else " (the default; --maze FILE picks another)"))
    try:
        schemas.key("alive", args.robot, role="run", id="x")
        world = world_options(args, load_maze(maze))  # --slip, --start-pose: refused before anything starts
    except (ValueError, MazeError, OptionError) as exc:
        return fail("run", str(exc))
    if not 1 <= args.robots <= MAX_ROBOTS:
        return fail("run", f"--robots {args.robots}: from 1 to {MAX_ROBOTS}")
    if args.robots > 1 and args.robot != "hex1":
        return fail("run", f"--robots {args.robots} names its robots hex1..hex{args.robots}: give --robot or --robots, not both")
    robots = [args.robot] if args.robots == 1 else [f"hex{k}" for k in range(1, args.robots + 1)]
    if args.firmware == "avr":
        missing = [str(p) for p in missing_elfs()]
        if missing:
            return fail("run", f"{', '.join(missing)} missing: `make firmware` builds them (`make run FIRMWARE=avr` "
                        "does)")
    else:
        libs = [host_lib_dir() / f"lib{u}.so" for u in ("motor", "sensor")]
        missing = [str(p) for p in libs if not p.is_file()]
        if missing:
            return fail("run", f"{', '.join(missing)} missing: `make host-libs` builds them (`make run` does; for an "
                        "installed hexwire, before building its wheel, or point HEXWIRE_HOST_LIBS at them)")
    if not 0 < args.port < 65536 or not _port_free(args.port):
        return fail("run", f"port {args.port} is not free on 127.0.0.1 (--port N picks another)")
    hub_port = int(hub_endpoint().rsplit(":", 1)[1])
    if not _port_free(hub_port):
        return fail("run", f"the zenoh hub port {hub_endpoint()} is taken: another hexwire process is running on this "
                     "machine (stop it, or set HEXWIRE_ZENOH_PORT to another port)")
    record_dir = Path(args.record_dir) if args.record_dir else DEFAULT_RECORD_DIR

    sup = Supervisor()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, sup.stopping.set)
    try:
        run_dir = RunDir()
    except OSError as exc:
        return fail("run", f"cannot make a temporary folder under {run_dirs_parent()}: {exc.strerror or exc}")
    session = open_session()  # the first session on the hub port: the hub the children join
    beats = Heartbeats()
    # the first robot's children are "sim", "brain", "edge"; the others' "sim-hex2", ...
    suffix = {r: "" if k == 0 else f"-{r}" for k, r in enumerate(robots)}
    watches = {r: _Watch(session, r, beats, suffix[r]) for r in robots}
    watch = watches[robots[0]]
    runs = RobotRuns(robots)
    probes: list[Probe] = []
    recorded: list[dict] = []

    def recorder_line(line: str) -> None:
        if line.startswith("{") and '"files"' in line:
            try:
                recorded.append(json.loads(line))
            except ValueError:
                pass

    for d in run_dir.removed:
        print(f"hexwire run: removed {d}, left behind by a run that is gone", file=sys.stderr, flush=True)
    tmp = run_dir.path
    spi_dirs = {r: tmp / f"spi{suffix[r]}" for r in robots}
    summaries = {r: tmp / f"summary{suffix[r]}.json" for r in robots}
    status_file = tmp / "recorder-status.json"
    robot = ["--robot", args.robot]
    # With one robot a new run is a new recording too (the Replay view replays a file through a brain
    # that starts once); with several, one recorder records them all and goes on.
    own_recorder = len(robots) == 1
    stop_order = (["console"] + [f"brain{suffix[r]}" for r in robots] + [f"edge{suffix[r]}" for r in robots] + ["recorder"]
                  + [f"sim{suffix[r]}" for r in robots])

    def robot_children(r: str) -> list[str]:
        """A robot's children in the order they stop (the edge while the simulator still answers)."""
        return [f"brain{suffix[r]}", f"edge{suffix[r]}"] + (["recorder"] if own_recorder else []) + [f"sim{suffix[r]}"]

    def robot_of(name: str) -> str | None:
        return next((r for r in robots if name in robot_children(r) and not name.startswith("recorder")), None)

    def wait_all(steps) -> bool:
        """sup.wait for each step; another robot's simulator ending meanwhile is that robot's end of run."""
        for ready, what in steps:
            while True:
                try:
                    if not sup.wait(ready, what):
                        return False
                    break
                except ChildDied as exc:
                    other = robot_of(exc.child.name)
                    if other is None or exc.child.name != f"sim{suffix[other]}" or exc.child.proc.returncode != 0:
                        raise
                    robot_out(other, exc.child)
        return True

    def start_sim_and_brain(r: str) -> list:
        for sock in ("spi0.0.sock", "spi1.0.sock"):  # a socket the last simulator left must not pass for the new one's
            (spi_dirs[r] / sock).unlink(missing_ok=True)
        brains = watches[r].ids("brain")
        sup.start(f"sim{suffix[r]}", HEXWIRE + sim_argv(maze, spi_dirs[r], args.seed + robots.index(r), summaries[r],
                                                        args.firmware, **world) + ["--robot", r])
        sup.start(f"brain{suffix[r]}", HEXWIRE + ["brain", "--robot", r])
        return [(lambda d=spi_dirs[r]: (d / "spi0.0.sock").exists() and (d / "spi1.0.sock").exists(), f"the simulator's SPI sockets ({r})"),
                (lambda w=watches[r]: bool(w.ids("brain") - brains), f"the brain's liveliness token ({r})")]

    def start_recorder() -> None:
        params = _brain_params(session, args.robot)
        meta = {"maze": maze.stem, "seed": args.seed, "firmware": args.firmware, "started_by": "hexwire run"}
        if params is not None:
            meta["brain_params"] = params
        sup.start("recorder", HEXWIRE + ["record", "--out", f"{record_dir}{os.sep}", "--status", str(status_file)]
                  + [a for k, v in meta.items() for a in ("--meta", f"{k}={v}")] + robot, on_line=recorder_line)

    def start_edge(r: str) -> list:
        edges = watches[r].ids("edge")
        sup.start(f"edge{suffix[r]}", HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", str(spi_dirs[r]), "--no-button",
                                                 "--robot", r])
        w = watches[r]
        return [(w.truth.is_set, f"the simulator's truth on zenoh ({r})"),
                (lambda: bool(w.ids("edge") - edges), f"the edge's liveliness token ({r})"),
                (w.ranges.is_set, f"the edge's sensor ranges ({r})")]

    def robot_out(r: str, sim: Child) -> None:
        """The robot's simulator ended with 0: its run is over, the stack stays up."""
        summary = _summary(summaries[r])
        sup.children.pop(sim.name)
        sup.ended[sim.name] = sim.stop()
        names = robot_children(r)
        beats.forget(names)
        sup.retire(names)
        out = runs.out(r, summary)
        print(f"hexwire run: {r}: {out.why} after {out.out_s or 0:.1f} s ({out.collisions} collisions); the stack stays "
              f"up: the console offers a new run", file=sys.stderr, flush=True)

    def new_run(r: str) -> None:
        """The robot's simulator, brain and edge (and with one robot the recorder) start again."""
        names = robot_children(r)
        beats.forget(names)
        sup.retire(names)   # mid-run, its children stop as at the end of a run
        watches[r].fresh()
        print(f"hexwire run: {r}: a new run", file=sys.stderr, flush=True)
        try:
            if wait_all(start_sim_and_brain(r)):
                if own_recorder:
                    start_recorder()
                steps = start_edge(r)
                if own_recorder:
                    steps.append((lambda: watch.alive("recorder"), "the recorder's liveliness token"))
                if wait_all(steps):
                    beats.start(names)
                    runs.running(r)
        except ChildDied as exc:
            if exc.child.name not in names:
                raise
            runs.failed(r, f"the {exc.child.name} exited with code {exc.child.proc.returncode}")
            _report_exit(exc.child, summaries[r])
            sup.retire(names)
        except TimeoutError as exc:
            runs.failed(r, str(exc))
            print(f"hexwire run: {r}: the new run did not come up: {exc}", file=sys.stderr, flush=True)
            sup.retire(names)

    def control(request: dict) -> dict:
        op = request.get("op")
        if op == "status":
            return {"robots": runs.view(), "restarts": ["simulator", "brain", "edge"] + (["recorder"] if own_recorder else [])}
        if op == "new_run":
            why = runs.ask_new_run(str(request.get("robot")))
            if why:
                return {"error": why}
            sup.requests.put(NewRun(str(request["robot"])))
            return {"ok": True}
        return {"error": f"unknown op {str(op)[:40]!r}: status or new_run"}

    code = 0
    controller = None
    try:
        controller = RunControlServer(str(tmp / "control.sock"), control)
        steps = []
        for r in robots:
            steps += start_sim_and_brain(r)
        if wait_all(steps):
            steps = []
            for r in robots:
                steps += start_edge(r)
            start_recorder()
            sup.start("console", HEXWIRE + ["console", "--port", str(args.port), "--maze", str(maze),
                                            "--run-control", controller.path, "--live-recordings", str(record_dir)] + robot)
            steps += [(lambda: watch.alive("recorder"), "the recorder's liveliness token"),
                      (lambda: _console_answers(args.port), "the console answering HTTP")]
            if wait_all(steps):
                beats.start(sup.children)
                probes += [Probe(f"brain{suffix[r]}", lambda r=r: _brain_answers(session, r), beats) for r in robots]
                probes += [Probe("console", lambda: _console_answers(args.port), beats),
                           Probe("recorder", lambda: _status_age(status_file), beats)]
                which = f"robot {args.robot}" if len(robots) == 1 else f"robots {', '.join(robots)}"
                print(f"hexwire run: {maze.stem} maze, {which}, {args.firmware} firmware; ops console at "
                      f"http://127.0.0.1:{args.port}/ (Ctrl-C stops everything)", flush=True)
                while True:
                    ended = sup.watch(beats)
                    if ended is None:
                        break
                    if isinstance(ended, NewRun):
                        new_run(ended.robot)
                        continue
                    if isinstance(ended, Stall):
                        code = _report_stall(ended)
                        break
                    r = robot_of(ended.name)
                    if r is not None and ended.name == f"sim{suffix[r]}" and ended.proc.returncode == 0:
                        robot_out(r, ended)
                        continue
                    code = _report_exit(ended, summaries.get(r, summaries[robots[0]]))
                    break
    except ChildDied as exc:
        code = _report_exit(exc.child, summaries.get(robot_of(exc.child.name), summaries[robots[0]]))
    except TimeoutError as exc:
        print(f"hexwire run: {exc}; stopping", file=sys.stderr, flush=True)
        code = 1
    finally:
        for p in probes:
            p.close()
        if controller is not None:
            controller.close()
        print("hexwire run: stopping " + ", ".join(n for n in stop_order if n in sup.children), file=sys.stderr, flush=True)
        codes = {**sup.ended, **sup.stop_all(stop_order)}
        for w in watches.values():
            w.close()
        session.close()
        bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGTERM)}
        if bad and code == 0:
            print("hexwire run: unclean exits: " + ", ".join(f"{n} {c}" for n, c in bad.items()), file=sys.stderr)
            code = 1
        for r in recorded:
            refused, dropped = sum(r.get("refused", {}).values()), r.get("dropped", 0)
            print(f"hexwire run: recorded {r.get('messages')} messages to {', '.join(r.get('files', []))} "
                  f"({refused} refused payloads kept raw, {dropped} dropped)", flush=True)
        for r, file in summaries.items():
            s = _summary(file)
            if s is None:
                continue
            which = "" if len(robots) == 1 else f" of {r}"
            print(f"hexwire run: simulator{which} ({s.get('firmware', args.firmware)} firmware): {s.get('sim_time_s', 0):.1f} s, "
                  f"exited {s.get('exited')}, "
                  f"collisions {s.get('collisions')}, path {s.get('path_length_m', 0):.2f} m", file=sys.stderr, flush=True)
        run_dir.close()
    return code


def _summary(file: Path) -> dict | None:
    """The simulator's summary JSON (None: not written, or not readable)."""
    try:
        return json.loads(file.read_text())
    except (OSError, ValueError):
        return None


def sim_argv(maze: Path, spi_dir: Path, seed: int, summary_file: Path, firmware: str, slip: float = 0.0,
             start_pose: tuple[float, float, float] | None = None) -> list[str]:
    """The `hexwire sim` child's arguments (after HEXWIRE; the robot is appended); --slip and
    --start-pose only when given."""
    argv = ["sim", "--maze", str(maze), "--spi-dir", str(spi_dir), "--seed", str(seed), "--summary", str(summary_file),
            "--firmware", firmware]
    if slip:
        argv += ["--slip", repr(float(slip))]
    if start_pose is not None:
        argv.append("--start-pose=" + ",".join(repr(float(v)) for v in start_pose))
    return argv


def _report_stall(stall: Stall) -> int:
    child = stall.child
    state = child.state()
    print(f"hexwire run: the {child.name} stopped answering for {stall.silent_s:.0f} s "
          f"({SIGNS.get(child.name, 'no sign of work')}{f'; its process is {state}' if state else ''}); "
          f"stopping everything. Its last output:\n{child.last_words()}", file=sys.stderr, flush=True)
    return 1


def _report_exit(child: Child, summary_file: Path) -> int:
    code = child.proc.returncode
    if child.name.partition("-")[0] == "sim" and code == 0:
        left = summary_file.is_file() and json.loads(summary_file.read_text()).get("exited")
        why = "the robot left the maze" if left else "it stopped by itself"
        print(f"hexwire run: the simulator finished ({why}); stopping the rest", file=sys.stderr, flush=True)
        return 0
    print(f"hexwire run: the {child.name} exited with code {code}; its last output:\n{child.last_words()}",
          file=sys.stderr, flush=True)
    return 1
