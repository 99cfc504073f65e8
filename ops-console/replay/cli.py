"""`hexwire replay FILE... [--check] [--bless] [--params FILE] [--report FILE] [--publish]`.

Several files are replayed in parallel processes (one per core, at most one per file); each file's
verdict and figures are printed in the order the files were given, and the exit status is the worst
of them (2 over 1 over 0)."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from hexwire import progress, schemas
from hexwire.brain import params as brain_params
from hexwire.brain import replay
from hexwire.record.mcap_log import REFUSED_METADATA, McapLog
from hexwire.record.recording import RecordingError, load
from hexwire.zsession import open_session


def bless(recording, result, path: str) -> int:
    """Rewrite the file's brain outputs with the replayed ones, keeping every other record (the raw
    payloads too: written again, they go back to their raw channels)."""
    produced = sorted(((t, i, name, msg) for i, (t, name, msg) in enumerate(result.produced)), key=lambda x: (x[0], x[1]))
    robot = recording.robot
    tmp = path + ".blessing"
    written = 0
    with open(tmp, "wb") as f:
        log = McapLog(f, recording.metadata.get("hexwire", {}))
        j = 0
        kept = sorted(recording.records + recording.refused, key=lambda r: r.log_time_ns)  # raw payloads too
        for r in kept:
            if robot and r.robot == robot and replay.is_brain_output(r):
                continue
            while j < len(produced) and produced[j][0] < r.log_time_ns:
                t, _, name, msg = produced[j]
                log.write(schemas.key(name, robot), schemas.canonical_json(msg), t)
                j += 1
                written += 1
            log.write(r.key, r.data, r.log_time_ns)
            # outputs of this very input come right after it
            while j < len(produced) and produced[j][0] == r.log_time_ns:
                t, _, name, msg = produced[j]
                log.write(schemas.key(name, robot), schemas.canonical_json(msg), t)
                j += 1
                written += 1
        for t, _, name, msg in produced[j:]:
            log.write(schemas.key(name, robot), schemas.canonical_json(msg), t)
            written += 1
        log.finish({n: m for n, m in recording.metadata.items() if n not in ("hexwire", REFUSED_METADATA)})
    os.replace(tmp, path)
    return written


def publish(recording, result, robot: str, config: str | None) -> None:
    """Re-publish inputs and replayed outputs at recorded pace under `<robot>-replay`."""

    target = f"{robot}-replay"
    events = [(r.log_time_ns, r.name, r.message) for r in recording.records
              if r.robot == robot and r.name in replay.INPUTS and r.message is not None]
    events += [(t, name, msg) for t, name, msg in result.produced]
    events.sort(key=lambda e: e[0])
    session = open_session(config)
    try:
        pubs = {}
        start_wall, start_rec = time.monotonic(), events[0][0] if events else 0
        for t, name, msg in events:
            delay = (t - start_rec) / 1e9 - (time.monotonic() - start_wall)
            if delay > 0:
                time.sleep(delay)
            if name not in pubs:
                pubs[name] = session.declare_publisher(schemas.key(name, target))
            pubs[name].put(schemas.canonical_json(msg))
    finally:
        session.close()


def run_replay(args) -> int:
    files = args.file
    if len(files) == 1:
        args.file = files[0]
        return replay_one(args)
    for flag in ("report", "publish", "bless"):
        if getattr(args, flag):
            print(f"hexwire replay: --{flag} takes one file ({len(files)} given)", file=sys.stderr)
            return 2
    workers = max(1, min(len(files), os.cpu_count() or 1))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        done = list(pool.map(_replay_captured, [argparse.Namespace(**{**vars(args), "file": f}) for f in files]))
    codes, reports = [], []
    for code, out, err in done:  # in the order given
        sys.stderr.write(err)
        if args.json:  # one JSON document still: the list of the reports, null for a file not replayed
            reports.append(json.loads(out) if out.strip() else None)
        else:
            sys.stdout.write(out)
        codes.append(code)
    if args.json:
        print(json.dumps(reports, indent=2))
    sys.stdout.flush()
    return 2 if 2 in codes else max(codes)


def _replay_captured(args) -> tuple[int, str, str]:
    """replay_one in a worker process: its exit status, standard output and standard error."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = replay_one(args)
    return code, out.getvalue(), err.getvalue()


def replay_one(args) -> int:
    try:
        with progress.bar(f"reading {os.path.basename(args.file)}", " msg") as b:
            recording = load(args.file, progress.tracker(b))
    except RecordingError as exc:
        print(f"hexwire replay: {exc}", file=sys.stderr)
        return 2
    params = None
    if args.params:
        try:
            params = brain_params.load(args.params)
        except Exception as exc:  # the params module names the file and the bad field
            print(f"hexwire replay: --params {args.params}: {exc}", file=sys.stderr)
            return 2
    if not recording.robot:
        print(f"hexwire replay: {args.file}: no hexwire messages in it", file=sys.stderr)
        return 2
    with progress.bar(f"replay {os.path.basename(args.file)}", " msg") as b:
        result = replay.run(recording, params, progress.tracker(b))
    figures = replay.metrics(result)
    first = result.first
    start_ns = recording.records[0].log_time_ns if recording.records else 0
    report = {
        "file": args.file, "robot": recording.robot, "inputs": result.inputs, "outputs_compared": result.compared,
        "divergences": len(result.divergences),
        "first_divergence": None if first is None else {
            "time_s": round((first.log_time_ns - start_ns) / 1e9, 6), "log_time_ns": first.log_time_ns,
            "key": first.key, "index": first.index,
            "expected": first.expected, "got": first.got},
        "metrics": figures,
    }
    nothing = result.compared == 0
    # --json: standard output holds the report, one JSON document; the verdict goes to stderr
    say = sys.stderr if args.json else sys.stdout
    if nothing:  # e.g. a recording of the edge alone: no check has been made, so --check fails
        what = (f"{result.inputs} brain inputs but no brain outputs, recorded or replayed" if result.inputs else
                f"no brain inputs ({', '.join(sorted(replay.INPUTS))}) and no brain outputs ({', '.join(replay.OUTPUTS)})")
        print(f"hexwire replay: {args.file}: nothing to compare: {what} of robot {recording.robot}"
              + ("; --check fails" if args.check else ""), file=sys.stderr)
        print(f"replay {args.file}: 0 outputs compared, nothing to compare", file=say)
    elif first is None:
        print(f"replay {args.file}: {result.compared} outputs compared, identical", file=say)
    else:
        print(f"replay {args.file}: {len(result.divergences)} of {result.compared} outputs differ; first at "
              f"t={(first.log_time_ns - start_ns) / 1e9:.3f} s into the recording on {first.key} (#{first.index})\n"
              f"  expected: {first.expected}\n  got:      {first.got}", file=say)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(json.dumps(figures, indent=2))
    if args.report:
        with open(args.report, "w") as f:
            json.dump(report, f, indent=2)
    if args.bless:
        n = bless(recording, result, args.file)
        print(f"blessed {args.file}: {n} brain outputs rewritten, inputs kept", file=sys.stderr if args.json else sys.stdout)
    if args.publish:
        publish(recording, result, recording.robot, args.zenoh_config)
    return 1 if (args.check and (first is not None or nothing) and not args.bless) else 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="replay a recording through the brain and compare its outputs",
        description="Feeds a recording's brain inputs through the brain core on the recorded clock and compares every output with the recorded one, byte for byte; --check exits 1 on a divergence, --bless rewrites the expected outputs.")
    p.add_argument("file", nargs="+", help="an MCAP recording; several are replayed in parallel, reported in the order given")
    p.add_argument("--check", action="store_true", help="exit 1 on any divergence")
    p.add_argument("--json", action="store_true",
                   help="print the report (what --report writes) as the one JSON document on stdout; the verdict on stderr")
    p.add_argument("--bless", action="store_true", help="rewrite the expected outputs, keeping the inputs")
    p.add_argument("--params", metavar="FILE", help="replay with the brain parameters of this file")
    p.add_argument("--report", metavar="FILE", help="write the report as JSON to this file")
    p.add_argument("--publish", action="store_true", help="also re-publish at recorded pace as robot <r>-replay")
    p.add_argument("--zenoh-config", metavar="FILE", help="zenoh config file for --publish")
    p.set_defaults(run=run_replay)
