"""The robot through a generated maze with the brain on the laptop side of a faulty link (issue 26):
the link rig (tests/link_rig/) puts the robot side (`hexwire sim`, `hexwire edge --bus sim` as
the TLS router of `hexwire keys`, a recorder) and the laptop side (`hexwire brain`, optionally
`hexwire console`) in two network namespaces with toxiproxy between them, holds the link to a
profile (latency +- jitter each way), switches the edge to auto as an operator would, and applies
each fault in turn, a gap of walking between two.

Per fault it prints, from a robot-side session (sim/truth, sensor/ranges, cmd/walk as the edge's
router delivers them, edge/stats, brain/stats, mode, the brain's liveliness token):
- when the robot stood (s after the fault began) and walked again (s after the link came back);
- what each side lost: sensor frames the edge published against those the brain got
  (brain/stats), walks the brain put (its seq) against those that reached the edge, and what the
  edge refused or stopped for (edge/stats);
- the brain's decision latency across the link: the age of the sensor frame a walk was computed
  from (its stamp_ns, the edge's clock) when the walk reached the robot;
then the run's exit time and collisions. A process that exits (a brain that cannot connect) is
reported with its last words; the run goes on without it.

    .venv/bin/python bench/bench_link.py [--profile wifi|congested|none | --latency MS --jitter MS]
        [--faults bandwidth stall3 reset8 stall15] [--size 7x6] [--loops 4] [--maze-seed 1] [--seed 1]
        [--maze FILE] [--gap 12] [--timeout 400] [--loopback] [--console] [--json FILE] [--keep DIR]

Root and `make setup` (toxiproxy) are needed; without namespaces (not root) it says so and runs
on loopback, or refuses with --require-netns."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from hexwire import schemas
from hexwire.record.recording import load as load_recording
from hexwire.sim.mazegen import generate

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from link_rig import children, figures  # noqa: E402  (tests/link_rig/: the rig is shared with its test)
from link_rig.faults import FAULTS, PROFILES  # noqa: E402
from link_rig.netns import NetnsError, Topology  # noqa: E402
from link_rig.rig import Rig, RigError  # noqa: E402

ROBOT = "hex1"
WATCHED = ("sim_truth", "sensor_ranges", "cmd_walk", "edge_stats", "brain_stats", "mode")


class Watch:
    """What the robot side sees, each sample with the time it arrived (CLOCK_MONOTONIC, s)."""

    def __init__(self, session):
        self.lock = threading.Lock()
        self.truth, self.ranges, self.walks, self.edge_stats, self.brain_stats = [], [], [], [], []
        self.modes, self.tokens = [], []
        self.last_truth: dict | None = None
        self._subs = [session.declare_subscriber(schemas.key(n, ROBOT), self._on(n)) for n in WATCHED]
        self._subs.append(session.liveliness().declare_subscriber(f"hex/{ROBOT}/alive/brain/**", self._on_token,
                                                                  history=True))

    def _on(self, name):
        def callback(sample):
            t = time.monotonic()
            try:
                m = json.loads(sample.payload.to_bytes())
            except ValueError:
                return
            with self.lock:
                if name == "sim_truth":
                    self.truth.append((t, m["x"], m["y"], m["heading"], m["collisions"], m["exited"]))
                    self.last_truth = m
                elif name == "sensor_ranges":
                    self.ranges.append((t, m["seq"]))
                elif name == "cmd_walk":
                    self.walks.append((t, m["stamp_ns"], m["seq"]))
                elif name == "edge_stats":
                    self.edge_stats.append((t, m.get("errors", {})))
                elif name == "brain_stats":  # every frame it got: those it acted on and those a newer one overtook
                    got = m["inputs"].get("sensor_ranges", 0) + m.get("skipped", {}).get("sensor_ranges", 0)
                    self.brain_stats.append((m["stamp_ns"] / 1e9, got))
                elif name == "mode":
                    reason = f"{'auto' if m['auto'] else 'manual'}: {m['reason']}"
                    if not self.modes or self.modes[-1][1] != reason:
                        self.modes.append((t, reason))
        return callback

    def _on_token(self, sample):
        with self.lock:
            self.tokens.append((time.monotonic(), "up" if sample.kind == zenoh.SampleKind.PUT else "gone"))

    def walking(self) -> bool:
        """The body went forward or sideways in the last 0.3 s. A strict rotation is not walking: the
        motor unit ends it on its own, so a fault begun in one would time the rotation's end."""
        with self.lock:
            recent = self.truth[-60:]
        if not recent:
            return False
        recent = [s for s in recent if s[0] >= recent[-1][0] - 0.3]
        a, b = recent[0], recent[-1]
        return b[0] - a[0] > 0.2 and math.hypot(b[1] - a[1], b[2] - a[2]) > 0.015


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", choices=sorted(PROFILES), default="wifi",
                    help="the link's standing latency +- jitter each way: " +
                         ", ".join(f"{k} {a} +- {b} ms" for k, (a, b) in PROFILES.items()) + " (default wifi)")
    ap.add_argument("--latency", type=int, metavar="MS", help="latency each way in ms (instead of --profile)")
    ap.add_argument("--jitter", type=int, metavar="MS", help="jitter each way in ms (with --latency; default 0)")
    ap.add_argument("--faults", nargs="*", default=["bandwidth", "stall3", "reset8", "stall15"], metavar="FAULT",
                    help=f"the faults in order, of {', '.join(FAULTS)} (default: all four; none: the profile alone)")
    ap.add_argument("--size", default="7x6", metavar="ROWSxCOLS", help="generated maze size (default 7x6)")
    ap.add_argument("--loops", type=int, default=4, help="walls knocked out of the perfect maze (default 4)")
    ap.add_argument("--maze-seed", type=int, default=1, help="the maze generator's seed (default 1)")
    ap.add_argument("--maze", type=Path, help="a maze file instead of a generated one")
    ap.add_argument("--seed", type=int, default=1, help="the simulator's seed (default 1)")
    ap.add_argument("--warmup", type=float, default=8.0, help="s of walking in auto before the first fault (default 8)")
    ap.add_argument("--gap", type=float, default=12.0, help="s after each fault before the next (default 12)")
    ap.add_argument("--timeout", type=float, default=400.0, help="s in auto before the run is given up (default 400)")
    ap.add_argument("--loopback", action="store_true", help="no namespaces: both sides on 127.0.0.1")
    ap.add_argument("--require-netns", action="store_true", help="refuse to run when namespaces cannot be made")
    ap.add_argument("--console", action="store_true", help="also run `hexwire console` on the laptop side")
    ap.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON to FILE")
    ap.add_argument("--keep", type=Path, metavar="DIR", help="work in DIR and keep it (logs, keys, the recording)")
    args = ap.parse_args(argv)
    for f in args.faults:
        if f not in FAULTS:
            ap.error(f"--faults: {f!r} is not a fault; the faults are {', '.join(FAULTS)}")
    if args.jitter is not None and args.latency is None:
        ap.error("--jitter needs --latency")
    args.latency_ms, args.jitter_ms = ((args.latency, args.jitter or 0) if args.latency is not None
                                       else PROFILES[args.profile])
    if args.latency_ms < 0 or not 0 <= args.jitter_ms <= args.latency_ms:
        ap.error(f"--latency {args.latency_ms} --jitter {args.jitter_ms}: both >= 0, the jitter at most the latency")
    try:
        rows, cols = (int(v) for v in args.size.lower().split("x"))
        if rows < 2 or cols < 2:
            raise ValueError
    except ValueError:
        ap.error(f"--size {args.size!r}: ROWSxCOLS, each at least 2 (e.g. 7x6)")
    args.rows, args.cols = rows, cols
    if args.maze is not None and not args.maze.is_file():
        ap.error(f"--maze {args.maze}: no such file")
    if args.loops < 0:
        ap.error("--loops: at least 0")
    if args.keep is not None and args.keep.exists() and any(args.keep.iterdir()):
        ap.error(f"--keep {args.keep}: not empty (each run needs a new folder)")
    return args


def topology(args) -> Topology:
    if args.loopback:
        return Topology.loopback("--loopback")
    try:
        return Topology.make()
    except NetnsError as exc:
        if args.require_netns:
            raise SystemExit(f"bench_link: {exc}")
        print(f"bench_link: no namespaces ({exc}); both sides on loopback", file=sys.stderr)
        return Topology.loopback(str(exc))


class Run:
    def __init__(self, rig: Rig, watch: Watch):
        self.rig, self.watch = rig, watch
        self.exits: dict[str, tuple[float, int, str]] = {}
        self.t_exit: float | None = None
        self.t0 = time.monotonic()

    def check(self) -> None:
        now = time.monotonic()
        for name, code in self.rig.exited().items():
            if name not in self.exits:
                last = children.tail(self.rig.procs[name], 400).strip().splitlines()
                self.exits[name] = (now, code, last[-1] if last else "")
                print(f"  [{name} exited with {code} at +{now - self.t0:.1f} s: {self.exits[name][2]}]", flush=True)
        t = self.watch.last_truth
        if self.t_exit is None and t is not None and t["exited"]:
            self.t_exit = now

    def sleep(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.check()
            time.sleep(min(0.1, max(0.0, end - time.monotonic())))

    def over(self) -> bool:
        return self.t_exit is not None or "sim" in self.exits


def wait_for(cond, timeout: float, what: str, run: Run) -> None:
    end = time.monotonic() + timeout
    while not cond():
        run.check()
        if time.monotonic() > end:
            raise RigError(f"no {what} within {timeout} s")
        time.sleep(0.1)


def drive(args, rig: Rig, maze: Path) -> dict:
    rig.start_robot(maze, seed=args.seed)
    watch = Watch(rig.observer())
    run = Run(rig, watch)
    rig.start_brain()
    if args.console:
        rig.start_console()
    wait_for(lambda: watch.brain_stats and watch.ranges, 60, "brain/stats and sensor/ranges at the robot", run)
    rig.observer().put(schemas.key("mode_set", ROBOT), schemas.canonical_json(
        {"stamp_ns": time.monotonic_ns(), "seq": 0, "auto": True, "source": "console"}))
    wait_for(lambda: watch.modes and watch.modes[-1][1].startswith("auto"), 10, "auto mode", run)
    t_auto = time.monotonic()
    wait_for(watch.walking, 30, "walking in auto", run)
    run.sleep(args.warmup)
    windows, skipped = [], []
    for name in args.faults:
        if run.over():
            skipped.append(name)
            continue
        fault = FAULTS[name]
        waited = time.monotonic()
        while not watch.walking() and time.monotonic() - waited < 15 and not run.over():
            run.sleep(0.05)  # a fault begun while the robot stands between two actions would say nothing
        begin = time.monotonic()
        print(f"  {name}: {fault.what} (+{begin - t_auto:.1f} s in auto"
              + ("" if watch.walking() else ", the robot not walking") + ")", flush=True)
        rig.link.begin(fault)
        run.sleep(fault.seconds)
        rig.link.end()
        back = time.monotonic()
        run.sleep(args.gap)
        windows.append((name, begin, back))
    end = t_auto + args.timeout
    while not run.over() and time.monotonic() < end and "brain" not in run.exits:
        run.sleep(0.5)
    run.sleep(1.0)
    t_end = time.monotonic()
    wins = [figures.Window(n, b, e, windows[k + 1][1] if k + 1 < len(windows) else t_end)
            for k, (n, b, e) in enumerate(windows)]
    return analyse(args, rig, run, watch, wins, skipped, t_auto, t_end)


def analyse(args, rig, run, watch, wins, skipped, t_auto, t_end) -> dict:
    with watch.lock:
        truth, walks, ranges = list(watch.truth), list(watch.walks), list(watch.ranges)
        edge_stats, brain_stats, modes, tokens = (list(watch.edge_stats), list(watch.brain_stats), list(watch.modes),
                                                  list(watch.tokens))
    offset = time.time() - time.monotonic()
    if args.keep:  # the raw samples, for a second look
        (rig.dir / "samples.json").write_text(json.dumps({
            "t_auto": t_auto, "windows": [w.__dict__ for w in wins], "truth": truth, "walks": walks, "ranges": ranges,
            "edge_stats": edge_stats, "brain_stats": brain_stats, "modes": modes, "tokens": tokens}))
    still = figures.still_intervals([s[:4] for s in truth])
    faults_out = []
    for w in wins:
        coll = [s[4] for s in truth if w.begin <= s[0] < w.until]
        faults_out.append({
            "fault": w.name, "what": FAULTS[w.name].what, "at_s": w.begin - t_auto,
            **figures.standing(still, w),
            "frames": figures.frames_lost(ranges, brain_stats, w, offset),
            "walks": figures.walks_lost(walks, w),
            "refused": figures.counter_delta(edge_stats, "cmd_walk.", w.begin, w.until),
            "stops": {k: v for k, v in figures.counter_delta(edge_stats, "", w.begin, w.until).items()
                      if k in ("deadman_stop", "liveliness_stop")},
            "latency": figures.walk_ages(walks, w.begin, w.until),
            "edge_said": [(t - w.begin, why) for t, why in modes if w.begin <= t < w.until],
            "brain_token": [(t - w.begin, what) for t, what in tokens if w.begin <= t < w.until],
            "collisions": (coll[-1] - coll[0]) if coll else None,
        })
    # the clean link: outside every fault and the 3 s after it
    clean = [x for x in walks if t_auto <= x[0] < t_end and not any(w.begin <= x[0] < w.back + 3 for w in wins)]
    last = truth[-1] if truth else None
    recorder = {}
    status = rig.dir / "recorder-status.json"
    if status.exists():
        try:
            recorder = json.loads(status.read_text())
        except ValueError:
            pass
    return {
        "topology": rig.net.describe(), "latency_ms": args.latency_ms, "jitter_ms": args.jitter_ms,
        "maze": str(args.maze) if args.maze else f"generated {args.rows}x{args.cols}, loops {args.loops}, "
                                                 f"maze seed {args.maze_seed}",
        "seed": args.seed, "faults": faults_out, "skipped": skipped,
        "clean_latency": figures.walk_ages(clean, 0, float("inf")),
        "exited_s": (run.t_exit - t_auto) if run.t_exit else None,
        "collisions": last[4] if last else None, "auto_s": t_end - t_auto,
        "exits": {n: {"at_s": t - t_auto, "code": c, "last": line} for n, (t, c, line) in run.exits.items()},
        "recorder_messages": recorder.get("messages"),
    }


def recorded_frames(folder: Path) -> dict:
    """The robot-side recording's sensor frames: how many, their seq span, and how many of the span it
    lacks (the recorder on the robot's side of the link must have every one, through every fault)."""
    seqs = sorted({r.message["seq"] for path in sorted(folder.glob("*.mcap"))
                   for r in load_recording(str(path)).records if r.key == f"hex/{ROBOT}/sensor/ranges"})
    if not seqs:
        return {"frames": 0, "first": None, "last": None, "missing": None}
    return {"frames": len(seqs), "first": seqs[0], "last": seqs[-1], "missing": seqs[-1] - seqs[0] + 1 - len(seqs)}


def show(r: dict) -> None:
    def s(v, unit=" s", fmt="{:.2f}"):
        return "-" if v is None else fmt.format(v) + unit
    print(f"\nlink: {r['topology']}")
    print(f"profile {r['latency_ms']} +- {r['jitter_ms']} ms each way; maze {r['maze']}; sim seed {r['seed']}")
    cl = r["clean_latency"]
    if cl["n"]:
        print(f"decision latency on the clean link (n {cl['n']}): median {cl['median_ms']:.0f} ms, "
              f"p90 {cl['p90_ms']:.0f}, max {cl['max_ms']:.0f}")
    for f in r["faults"]:
        fr, wk, lat = f["frames"], f["walks"], f["latency"]
        print(f"\n{f['fault']}: {f['what']}, at {f['at_s']:.1f} s in auto")
        print(f"  robot stood       {s(f['stood_s'])} after it began (stood {f['still_s']:.1f} s of the fault)")
        print(f"  walked again      {s(f['walked_again_s'])} after the link came back")
        took = fr["brain_got"]
        print(f"  sensor/ranges     edge published {fr['published']}, brain got {'-' if took is None else took}"
              # the brain's count is read from its once-a-second brain/stats: a few frames either way
              + ("" if took is None else f" (lost about {max(0, fr['published'] - took)})")
              + ("" if fr["robot_side_got"] == fr["published"] else f"; robot side got {fr['robot_side_got']}"))
        put = wk["put"]
        print(f"  cmd/walk          brain put {'-' if put is None else put}, reached the edge {wk['got']}"
              + ("" if put is None else f" (lost {put - wk['got']})")
              + f"; refused by the edge: {f['refused'] or 'none'}; edge stops: {f['stops'] or 'none'}")
        if lat["n"]:
            print(f"  decision latency  median {lat['median_ms']:.0f} ms, p90 {lat['p90_ms']:.0f}, max {lat['max_ms']:.0f}"
                  f" ({lat['stale']} of {lat['n']} walks older than {figures.STALE_S} s)")
        else:
            print("  decision latency  no walk reached the edge")
        for t, why in f["edge_said"][:4]:
            print(f"  edge said         +{t:.2f} s: {why}")
        if f["brain_token"]:
            print("  brain's token     " + ", ".join(f"{what} +{t:.2f} s" for t, what in f["brain_token"]))
        print(f"  collisions        {f['collisions']}")
    for name in r["skipped"]:
        print(f"\n{name}: not applied (the run was over)")
    print()
    for n, e in r["exits"].items():
        print(f"{n} exited with {e['code']} at {e['at_s']:.1f} s in auto: {e['last']}")
    print(f"exit: {s(r['exited_s'])} in auto" if r["exited_s"] else f"exit: not out after {r['auto_s']:.0f} s in auto")
    rec = r.get("recording") or {}
    print(f"collisions: {r['collisions']}; robot-side recorder: {r['recorder_messages']} messages, "
          f"{rec.get('frames')} sensor frames (seq {rec.get('first')}..{rec.get('last')}, {rec.get('missing')} missing)")
    print("\n| fault | stood (s after begin) | walked again (s after back) | ranges lost | walks lost "
          "| latency median / max (ms) | stale walks |")
    print("|---|---|---|---|---|---|---|")
    for f in r["faults"]:
        fr, wk, lat = f["frames"], f["walks"], f["latency"]
        lost_f = "-" if fr["brain_got"] is None else max(0, fr["published"] - fr["brain_got"])
        lost_w = "-" if wk["put"] is None else wk["put"] - wk["got"]
        med = f"{lat['median_ms']:.0f} / {lat['max_ms']:.0f}" if lat["n"] else "-"
        print(f"| {f['fault']} | {s(f['stood_s'], '')} | {s(f['walked_again_s'], '')} | {lost_f} of {fr['published']} "
              f"| {lost_w} | {med} | {lat.get('stale', '-')} |")


def main(argv=None) -> int:
    args = parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so the rig's finally takes everything down
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
        return bench(args, args.keep)
    with tempfile.TemporaryDirectory(prefix="bench-link-") as work:
        return bench(args, Path(work))


def bench(args, work: Path) -> int:
    maze = args.maze
    if maze is None:
        maze = work / "maze.maze"
        maze.write_text(generate(args.rows, args.cols, args.maze_seed, loops=args.loops, far_start=True))
    net = topology(args)
    try:
        with Rig(work, net, args.latency_ms, args.jitter_ms, ROBOT) as rig:
            print(f"bench_link: {net.describe()}; logs in {rig.logs}", flush=True)
            result = drive(args, rig, maze)
    except RigError as exc:
        print(f"bench_link: {exc}", file=sys.stderr)
        return 1
    finally:
        net.close()
    result["recording"] = recorded_frames(work / "recording")  # the recorder finished its file with the rig
    show(result)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
