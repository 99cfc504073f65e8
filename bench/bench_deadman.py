"""Deadman benchmark (prints figures, not a test): how soon the robot stops after its commander dies.

The real processes on a private loopback zenoh hub (HEXWIRE_ZENOH_PORT): `hexwire sim` (real time,
truth at 100 Hz), `hexwire edge --bus sim`, and per trial a commander: a process publishing
hex/<r>/cmd/walk at 10 Hz with source "console" (the edge is in manual mode), connected to the hub
only through a TCP proxy in this process. The commander walks for a random 1..2 s (so it dies at
any phase of a step) and then dies one of three ways, in turn:

  link_cut  the proxy stops forwarding in both directions, the connections stay open (radio gone)
  kill_9    SIGKILL
  sigstop   SIGSTOP (hung: its connection stays open, nothing more comes)

Per trial, times after the last command that reached the hub (its stamp_ns: the commander's
CLOCK_MONOTONIC when it was sent, the clock the edge stamps frames with):
  stop frame   the first walk frame with x = y = rotation = 0 on hex/<r>/spi/motor/frame
  body at rest when the simulator's true pose came to rest (hexwire.sim.rest: within 2 mm and
               0.01 rad of where it stays); truth stamps (simulated time) are mapped to the
               monotonic clock by the smallest receive-minus-stamp offset of the trial
Targets: stop frame <= 0.55 s and body at rest <= 0.6 s after the last command, in every trial
(exit code 1 when a trial misses one). Also printed: when the edge's deadman fired (the stamp of
the `mode` message it publishes then). The commander holds no liveliness token (the deadman alone); --token gives it the ops console's
token, as the real console holds, so a closed connection stops the robot at once.

    .venv/bin/python bench/bench_deadman.py                 # 100 trials, about 7 minutes
    .venv/bin/python bench/bench_deadman.py --trials 9 --token
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from children import free_port, start

from hexwire import schemas
from hexwire.frame import decode
from hexwire.maze import MAZES_DIR

REPO = Path(__file__).resolve().parent.parent
MAZE = MAZES_DIR / "corridor.maze"
HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
KINDS = ("link_cut", "kill_9", "sigstop")
TARGET_FRAME_S = 0.55
TARGET_REST_S = 0.6
COMMAND_PERIOD_S = 0.1
TRUTH_HZ = 100
STOP_PAYLOAD = bytes.fromhex("7F 7F 7F 00")  # walk x = y = rotation = 0, manual
AFTER_DEATH_S = 2.0         # watched after the death: deadman, the rest of a step, settling
CENTRE_X = 1.6              # the corridor's middle: each trial walks towards it


# ---- the commander (run as a child: bench_deadman.py --commander ...) -----------------------------
def commander(robot: str, endpoint: str, x: float, token: bool) -> None:
    import zenoh  # noqa: PLC0415

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')  # no listening endpoint: the proxy is its only link
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    session = zenoh.open(conf)
    pub = session.declare_publisher(schemas.key("cmd_walk", robot))
    # kept referenced for the process's life: a token nothing refers to is undeclared at once
    alive = session.liveliness().declare_token(schemas.key("alive", robot, role="console", id=f"bench{os.getpid()}")) \
        if token else None
    seq, due = 0, time.monotonic()
    while True:
        msg = {"stamp_ns": time.monotonic_ns(), "seq": seq, "x": x, "y": 0.0, "rotation": 0.0, "source": "console"}
        pub.put(schemas.canonical_json(schemas.validate("cmd_walk", msg)))
        seq += 1
        due += COMMAND_PERIOD_S
        time.sleep(max(0.0, due - time.monotonic()))
        assert alive is not None or not token


# ---- a TCP proxy that can cut its links without closing them ---------------------------------------
class Proxy:
    def __init__(self, target_port: int):
        self.target = ("127.0.0.1", target_port)
        self.listener = socket.socket()
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(8)
        self.port = self.listener.getsockname()[1]
        self.cut = threading.Event()
        self._socks: list[socket.socket] = []
        self._lock = threading.Lock()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                a, _ = self.listener.accept()
            except OSError:
                return
            b = socket.create_connection(self.target)
            for s in (a, b):
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._socks += [a, b]
            threading.Thread(target=self._pump, args=(a, b), daemon=True).start()
            threading.Thread(target=self._pump, args=(b, a), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        try:
            while True:
                data = src.recv(65536)
                if not data:
                    break
                if not self.cut.is_set():  # cut: bytes read and dropped, as on a dead radio link
                    dst.sendall(data)
            if not self.cut.is_set():  # one side closed (a killed process): so does the link
                dst.shutdown(socket.SHUT_WR)
        except OSError:
            pass

    def reset(self) -> None:
        """Close every link and forward again (between trials)."""
        with self._lock:
            socks, self._socks = self._socks, []
        for s in socks:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            s.close()
        self.cut.clear()


# ---- what this process (the hub) sees ------------------------------------------------------------
class Observer:
    def __init__(self, session, robot: str):
        self.session = session
        self.lock = threading.Lock()
        self.cmds: list[tuple[int, int]] = []                    # (receive, stamp)
        self.stops: list[int] = []                               # stop frame stamps
        self.truth: list[tuple[int, int, float, float, float]] = []  # (receive, stamp, x, y, heading)
        self.modes: list[tuple[int, int, str]] = []              # (receive, stamp, reason)
        self._subs = [
            session.declare_subscriber(schemas.key("cmd_walk", robot), self._on_cmd),
            session.declare_subscriber(schemas.key("spi_frame", robot, unit="motor"), self._on_frame),
            session.declare_subscriber(schemas.key("sim_truth", robot), self._on_truth),
            session.declare_subscriber(schemas.key("mode", robot), self._on_mode),
        ]

    def _on_cmd(self, s) -> None:
        now, m = time.monotonic_ns(), json.loads(s.payload.to_bytes())
        with self.lock:
            self.cmds.append((now, m["stamp_ns"]))

    def _on_frame(self, s) -> None:
        m = json.loads(s.payload.to_bytes())
        if m["direction"] == "mosi" and m["message"] == "walk" and decode(bytes.fromhex(m["bytes"])).payload == STOP_PAYLOAD:
            with self.lock:
                self.stops.append(m["stamp_ns"])

    def _on_truth(self, s) -> None:
        now, m = time.monotonic_ns(), json.loads(s.payload.to_bytes())
        with self.lock:
            self.truth.append((now, m["stamp_ns"], m["x"], m["y"], m["heading"]))

    def _on_mode(self, s) -> None:
        now, m = time.monotonic_ns(), json.loads(s.payload.to_bytes())
        with self.lock:
            self.modes.append((now, m["stamp_ns"], m["reason"]))

    def x(self) -> float | None:
        with self.lock:
            return self.truth[-1][2] if self.truth else None



def _wait(pred, timeout_s: float, what: str, procs: list[subprocess.Popen]) -> None:
    end = time.monotonic() + timeout_s
    while not pred():
        for p in procs:
            if p.poll() is not None:
                raise SystemExit(f"bench_deadman: {' '.join(map(str, p.args[:5]))} exited ({p.returncode}) while "
                                 f"waiting for {what}{_log_tail(p)}")
        if time.monotonic() > end:
            raise SystemExit(f"bench_deadman: no {what} within {timeout_s:g} s")
        time.sleep(0.02)


def _log_tail(p: subprocess.Popen) -> str:
    log = getattr(p, "log_path", None)
    if log is None or not Path(log).exists():
        return ""
    return "; its last output:\n" + "\n".join(Path(log).read_text(errors="replace").splitlines()[-15:])



def one_trial(kind: str, obs: Observer, proxy: Proxy, robot: str, walk_s: float, token: bool,
              stack: list[subprocess.Popen]) -> dict:
    from hexwire.sim.rest import moving_at, rest_since_ns  # noqa: PLC0415

    x = 1.0 if (obs.x() or 0.0) < CENTRE_X else -1.0
    t0 = time.monotonic_ns()
    # the console's Manual button while in manual: changes only the mode's reason, so the
    # `mode` message the deadman publishes (stamped when it fired) tells this trial's from the last
    obs.session.put(schemas.key("mode_set", robot), schemas.canonical_json(schemas.validate(
        "mode_set", {"stamp_ns": t0, "seq": 0, "auto": False, "source": "console"})))
    _wait(lambda: any(st >= t0 and "already in force" in reason for _, st, reason in obs.modes), 10,
          "the mode reason reset", stack)
    proc = subprocess.Popen([sys.executable, __file__, "--commander", "--robot", robot, "--x", str(x),
                             "--endpoint", f"tcp/127.0.0.1:{proxy.port}"] + (["--token"] if token else []),
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait(lambda: any(r >= t0 for r, _ in obs.cmds), 30, "command from the commander", stack + [proc])
        time.sleep(walk_s)
        if kind == "link_cut":
            proxy.cut.set()
        elif kind == "kill_9":
            proc.send_signal(signal.SIGKILL)
        else:
            proc.send_signal(signal.SIGSTOP)
        t_death = time.monotonic_ns()
        time.sleep(AFTER_DEATH_S)
    finally:
        proc.kill()  # SIGKILL ends a stopped process too
        proc.wait()
        proxy.reset()
    t_end = time.monotonic_ns()
    with obs.lock:
        last = max(st for r, st in obs.cmds if t0 <= r <= t_death + 50_000_000)
        stops = [st for st in obs.stops if st > last]
        truth = [t for t in obs.truth if last - 300_000_000 <= t[0] <= t_end]
        reasons = sorted({reason.split(":")[0] for _, st, reason in obs.modes
                          if st > last and "already in force" not in reason})
        fired = [st for _, st, reason in obs.modes if st > last and reason.startswith("deadman")]  # this trial's
    if not stops:
        raise SystemExit(f"bench_deadman: {kind}: no stop frame after the last command")
    offset = min(r - st for r, st, *_ in truth)
    trace = [(st + offset, tx, ty, th) for _, st, tx, ty, th in truth]
    rest = rest_since_ns(trace)
    # the edge's deadman fires deadman_ms after it took the last command in; it stamps `mode` then
    fired_s = (fired[0] - last) / 1e9 if fired else None
    return {"kind": kind, "frame_s": (stops[0] - last) / 1e9, "rest_s": max(0, rest - last) / 1e9,
            "fired_s": fired_s, "moving": moving_at(trace, last), "reasons": reasons, "walked_x": x}


def _stats(values: list[float]) -> str:
    v = sorted(values)
    p90 = v[min(len(v) - 1, int(round(0.9 * (len(v) - 1))))]
    return f"{v[0]:6.3f} {statistics.median(v):6.3f} {p90:6.3f} {v[-1]:6.3f}"


def report(results: list[dict]) -> int:
    print(f"\n{'kind':9} {'n':>3}  {'stop frame after last cmd (s)':>29}  {'body at rest after last cmd (s)':>31}  "
          f"{'frame->rest':>11}  moving  over target")
    print(f"{'':9} {'':>3}  {'min    med    p90    max':>29}  {'min    med    p90    max':>31}  {'max':>11}")
    bad = 0
    for kind in KINDS + ("all",):
        rs = [r for r in results if kind in ("all", r["kind"])]
        if not rs:
            continue
        over = sum(r["frame_s"] > TARGET_FRAME_S or r["rest_s"] > TARGET_REST_S for r in rs)
        if kind != "all":
            bad += over
        gap = max(r["rest_s"] - r["frame_s"] for r in rs)
        print(f"{kind:9} {len(rs):3d}  {_stats([r['frame_s'] for r in rs]):>29}  {_stats([r['rest_s'] for r in rs]):>31}  "
              f"{gap:11.3f}  {sum(r['moving'] for r in rs):3d}/{len(rs):<3d} {over:3d}")
    fired = [r["fired_s"] for r in results if r["fired_s"] is not None]
    if fired:
        print(f"\nedge deadman fired after the last command (s): min med p90 max {_stats(fired)}; "
              f"stop frame after it fired: max {max(r['frame_s'] - r['fired_s'] for r in results if r['fired_s'] is not None):.3f}")
    reasons = sorted({x for r in results for x in r["reasons"]})
    print(f"\ntargets: stop frame <= {TARGET_FRAME_S} s, body at rest <= {TARGET_REST_S} s after the last command; "
          f"{bad} of {len(results)} trials over")
    print(f"'moving': the body was moving when the last command went out; edge mode reasons seen: {', '.join(reasons)}")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=100, help="trials, the three kinds in turn (default 100)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the walking times (default 1)")
    ap.add_argument("--maze", default=str(MAZE), help="maze file (default mazes/corridor.maze)")
    ap.add_argument("--robot", default="hex1")
    ap.add_argument("--token", action="store_true", help="the commander holds the console's liveliness token")
    ap.add_argument("--commander", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--endpoint", help=argparse.SUPPRESS)
    ap.add_argument("--x", type=float, default=1.0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.commander:
        commander(args.robot, args.endpoint, args.x, args.token)
        return 0
    if args.trials < 1:
        ap.error("--trials must be at least 1")

    from hexwire.zsession import open_session  # noqa: PLC0415

    port = free_port()
    os.environ["HEXWIRE_ZENOH_PORT"] = str(port)
    session = open_session()  # the hub: the first session on the private port
    obs = Observer(session, args.robot)
    proxy = Proxy(port)
    rng = random.Random(args.seed)
    stack: list[subprocess.Popen] = []
    results: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="hexwire-deadman-") as spi:
        try:
            stack.append(start(HEXWIRE + ["sim", "--maze", args.maze, "--robot", args.robot, "--spi-dir", spi,
                                           "--truth-hz", str(TRUTH_HZ)], spi, "sim"))
            _wait(lambda: (Path(spi) / "spi1.0.sock").exists(), 30, "simulator sockets", stack)
            stack.append(start(HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", spi, "--robot", args.robot,
                                           "--no-button", "--node-id", "bench-deadman"], spi, "edge"))
            _wait(lambda: len(obs.truth) > 0, 30, "sim/truth", stack)
            time.sleep(6.0)  # boot, servo scan and stand-up (about 5 s of simulated time)
            print(f"bench_deadman: {args.trials} trials, hub on port {port}, truth at {TRUTH_HZ} Hz, "
                  f"commander {'with' if args.token else 'without'} a liveliness token", flush=True)
            for i in range(args.trials):
                kind = KINDS[i % len(KINDS)]
                r = one_trial(kind, obs, proxy, args.robot, rng.uniform(1.0, 2.0), args.token, stack)
                results.append(r)
                fired = "-" if r["fired_s"] is None else f"{r['fired_s']:.3f}"
                print(f"  {i + 1:3d} {kind:9} deadman {fired} s, stop frame {r['frame_s']:.3f} s, at rest {r['rest_s']:.3f} s"
                      f"{'' if r['moving'] else '  (not moving at the last command)'}  [{', '.join(r['reasons'])}]",
                      flush=True)
        finally:
            for p in reversed(stack):
                p.terminate()
            for p in stack:
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
            session.close()
    return report(results)


if __name__ == "__main__":
    sys.exit(main())
