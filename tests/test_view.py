"""`hexwire view`: recordings into rerun recordings that rerun reads back with the expected entities
and rows, the live mode against a real zenoh publisher, bad input refused with the reason."""

import json
import math
import os
import subprocess
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

os.environ.setdefault("RERUN_ANALYTICS", "false")  # before rerun is imported: no analytics notice

import pyarrow as pa
import pytest
import rerun as rr

from hexwire import schemas
from hexwire.cli import main
from hexwire.record.mcap_log import McapLog
from hexwire.ranges import measured
from hexwire.record.recording import load
from hexwire.ops.view.entities import RANGES
from hexwire.maze import MAZES_DIR, load as load_maze

from zenoh_helpers import subprocess_env, use_private_hub

ROOT = Path(__file__).resolve().parent.parent
CORRIDOR = ROOT / "recordings" / "corridor.mcap"
CORRIDOR_MAZE = MAZES_DIR / "corridor.maze"
TOOL = str(Path(sys.executable).parent / "hexwire")
RERUN = str(Path(sys.executable).parent / "rerun")


def rrd_rows(path):
    """entity path -> (rows, static) as rerun's own reader sees the file, and the rows' data."""
    rows, static, data = Counter(), {}, defaultdict(list)
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        rows[chunk.entity_path] += chunk.num_rows
        static[chunk.entity_path] = chunk.is_static
        table = chunk.to_record_batch()
        columns = {name: table.column(name) for name in table.schema.names if name != "rerun.controls.RowId"}
        temporal = {name for name, c in columns.items() if pa.types.is_temporal(c.type)}  # as integer ns
        for i in range(chunk.num_rows):
            data[chunk.entity_path].append({k: (c[i].value if k in temporal else c[i].as_py())
                                            for k, c in columns.items()})
    for path_rows in data.values():
        path_rows.sort(key=lambda r: r.get("time", 0))
    return rows, static, data


def test_corridor_recording_becomes_an_rrd_with_every_series_and_the_maze(tmp_path):
    out = tmp_path / "corridor.rrd"
    assert main(["view", str(CORRIDOR), "--out", str(out)]) == 0
    rows, static, data = rrd_rows(out)
    recording = load(str(CORRIDOR))
    start = recording.records[0].log_time_ns
    by_name = defaultdict(list)
    for r in recording.records:
        by_name[r.name].append(r)

    # out-of-range (null) readings and the LIDAR's no echo (the corridor's exit ahead all the way) are gaps
    no_echo = [r for r in by_name["sensor_ranges"] if r.message["lidar"] is not None and measured("lidar", r.message["lidar"]) is None]
    assert no_echo, "the corridor's LIDAR sees the open exit: no echo"
    for k in RANGES:
        recorded = [(r.log_time_ns - start, r.message[k]) for r in by_name["sensor_ranges"]
                    if measured(k, r.message[k]) is not None]
        assert rows.get(f"/ranges/{k}", 0) == len(recorded)
        assert [(d["time"], d["Scalars:scalars"][0]) for d in data.get(f"/ranges/{k}", [])] == recorded
    # the ground ahead's height, the unknown (null) ones gaps
    ground = [(r.log_time_ns - start, r.message["height_m"]) for r in by_name["sensor_ground"]
              if r.message["height_m"] is not None]
    assert [(d["time"], d["Scalars:scalars"][0]) for d in data.get("/ground/height_m", [])] == ground

    regulation = by_name["brain_regulation"]
    for loop in ("offset", "heading"):
        for term in ("p", "i", "d", "out"):
            got = [d["Scalars:scalars"][0] for d in data[f"/regulation/{loop}_pid/{term}"]]
            assert got == [r.message[f"{loop}_terms"][term] for r in regulation]
    assert rows["/regulation/offset_m"] == sum(r.message["offset_m"] is not None for r in regulation)
    for axis in ("x", "y", "rotation"):
        assert rows[f"/regulation/command/{axis}"] == len(regulation)
        assert rows[f"/walk/{axis}"] == len(by_name["cmd_walk"])
    # the stamp timeline carries the messages' own source time
    assert [d["stamp"] for d in data["/regulation/offset_pid/out"]] == [r.message["stamp_ns"] for r in regulation]

    decisions = data["/log/decisions"]
    assert [d["TextLog:text"][0].split(":")[0] for d in decisions] == [r.message["decision"] for r in by_name["brain_decision"]]
    assert by_name["brain_decision"][0].message["reason"] in decisions[0]["TextLog:text"][0]
    assert rows["/log/mode"] == len(by_name["mode"])
    assert rows["/edge/frames"] == len(by_name["edge_stats"])

    # the maze the metadata names, from the repository's mazes/, as static wall strips
    assert static["/world/maze"]
    strips = data["/world/maze"][0]["LineStrips3D:strips"]
    segments = load_maze(CORRIDOR_MAZE).segments
    assert len(strips) == len(segments)
    for strip, (x0, y0, x1, y1) in zip(strips, segments):
        assert [c for p in strip for c in p] == pytest.approx([x0, y0, 0.0, x1, y1, 0.0], abs=1e-6)
    # the golden runs carry the simulator's truth: the pose at each sample, the whole path once
    assert rows["/world/robot"] == len(by_name["sim_truth"]) > 100
    assert static["/world/path"]

    verify = subprocess.run([RERUN, "rrd", "verify", str(out)], capture_output=True, text=True,
                            env={"RERUN_ANALYTICS": "false", "PATH": "/usr/bin:/bin"})
    assert verify.returncode == 0, verify.stderr
    assert "analytics" not in (verify.stdout + verify.stderr).lower()


def _recording_with_truth(path, poses, maze="corridor"):
    """A short run: truth at 20 Hz along the given poses, one decision, ranges with gaps."""
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1", "maze": maze})
        for i, (x, y, heading) in enumerate(poses):
            t = 1_000_000_000 + i * 50_000_000
            truth = schemas.validate("sim_truth", {"stamp_ns": t, "seq": i, "x": x, "y": y, "heading": heading,
                                                   "collisions": 0, "exited": False})
            log.write(schemas.key("sim_truth", "hex1"), schemas.canonical_json(truth), t + 1)
            ranges = schemas.validate("sensor_ranges", {"stamp_ns": t, "seq": i, "ir_down": 0.12, "ir_fl": 0.3,
                                                        "ir_bl": None if i % 2 else 0.3, "ir_fr": 0.3, "ir_br": 0.3,
                                                        "lidar": 1.0 - y})
            log.write(schemas.key("sensor_ranges", "hex1"), schemas.canonical_json(ranges), t + 2)
        decision = schemas.validate("brain_decision", {"stamp_ns": 1_000_000_000, "seq": 0, "decision": "go_forward",
                                                       "reason": "ahead is open", "tile": [0, 0], "facing": "n",
                                                       "openings": {"left": False, "ahead": True, "right": False}})
        log.write(schemas.key("brain_decision", "hex1"), schemas.canonical_json(decision), 1_000_000_003)
        log.finish()


def test_truth_gives_the_pose_over_time_and_the_whole_path(tmp_path):
    poses = [(0.15, 0.15 + 0.01 * i, math.pi / 2 + 0.01 * i) for i in range(30)]
    src = tmp_path / "run.mcap"
    _recording_with_truth(src, poses)
    assert main(["view", str(src)]) == 0  # default: next to the input
    rows, static, data = rrd_rows(tmp_path / "run.rrd")
    assert rows["/world/robot"] == len(poses)
    for d, (x, y, heading) in zip(data["/world/robot"], poses):
        assert d["Points3D:positions"][0] == pytest.approx([x, y, 0.0], abs=1e-6)
        vx, vy, _ = d["Arrows3D:vectors"][0]
        assert math.atan2(vy, vx) == pytest.approx(heading, abs=1e-5)
    path = data["/world/path"][0]["LineStrips3D:strips"][0]
    assert static["/world/path"]
    assert [c for p in path for c in p] == pytest.approx([c for x, y, _ in poses for c in (x, y, 0.0)], abs=1e-6)
    assert rows["/ranges/ir_bl"] == len(range(0, len(poses), 2))
    assert rows["/truth/collisions"] == len(poses)
    assert data["/log/decisions"][0]["TextLog:text"][0] == \
        "go_forward: ahead is open (tile (0, 0), facing n, open ahead)"


def test_a_maze_named_but_not_on_this_machine_still_converts_without_walls(tmp_path, capsys):
    src = tmp_path / "elsewhere.mcap"
    _recording_with_truth(src, [(0.1, 0.1, 0.0), (0.2, 0.1, 0.0)], maze="no-such-maze")
    assert main(["view", str(src), "--out", str(tmp_path / "x.rrd")]) == 0
    assert "maze 'no-such-maze' not found" in capsys.readouterr().err
    rows, _, _ = rrd_rows(tmp_path / "x.rrd")
    assert "/world/maze" not in rows and rows["/world/robot"] == 2


@pytest.mark.parametrize("setup, args, expected", [
    ("missing", ["{d}/nope.mcap"], "nope.mcap: No such file or directory"),
    ("cut", ["{d}/cut.mcap"], "hexwire record --recover {d}/cut.mcap OUT"),
    ("garbage", ["{d}/garbage.mcap"], "not a readable MCAP file"),
    (None, [str(CORRIDOR), "--maze", "{d}/nope.maze"], "--maze: {d}/nope.maze: no such file"),
    ("badmaze", [str(CORRIDOR), "--maze", "{d}/bad.maze"], "bad.maze:"),
    (None, [str(CORRIDOR), "--out", "{d}/x.txt"], "ends in .rrd"),
    (None, [str(CORRIDOR), "--out", "{d}/no/such/x.rrd"], "does not exist"),
    (None, [str(CORRIDOR), "--live"], "not both"),
    (None, [], "give a recording"),
    (None, [str(CORRIDOR), "--duration", "3"], "--duration is for --live only"),
    (None, ["--live", "--duration", "0"], "must be more than 0"),
    (None, ["--live", "--robot", "a/b"], "--robot"),
])
def test_bad_input_is_refused_with_the_reason(tmp_path, capsys, setup, args, expected):
    if setup == "cut":
        data = CORRIDOR.read_bytes()
        (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    elif setup == "garbage":
        (tmp_path / "garbage.mcap").write_bytes(b"this is not mcap\n" * 10)
    elif setup == "badmaze":
        (tmp_path / "bad.maze").write_text("+--+\n|  x\n")
    assert main(["view", *[a.format(d=tmp_path) for a in args]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hexwire view: ") and expected.format(d=tmp_path) in err
    assert not list(tmp_path.glob("*.rrd"))


def test_live_view_logs_what_a_real_publisher_sends(tmp_path, monkeypatch):
    import zenoh

    from hexwire.zsession import open_session

    use_private_hub(monkeypatch)
    out = tmp_path / "live.rrd"
    session = open_session()
    try:
        ranges_pub = session.declare_publisher(schemas.key("sensor_ranges", "hex1"))
        truth_pub = session.declare_publisher(schemas.key("sim_truth", "hex1"))
        other_pub = session.declare_publisher(schemas.key("sensor_ranges", "hex2"))
        view = subprocess.Popen([TOOL, "view", "--live", "--duration", "4", "--out", str(out), "--maze",
                                 str(CORRIDOR_MAZE)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=subprocess_env())
        sent = {}
        i = 0
        while view.poll() is None:
            stamp = 10_000_000 * (i + 1)
            lidar = None if i % 3 == 0 else round(0.5 + 0.001 * i, 6)
            ranges = {"stamp_ns": stamp, "seq": i, "ir_down": 0.12, "ir_fl": 0.3, "ir_bl": 0.31, "ir_fr": 0.29,
                      "ir_br": 0.3, "lidar": lidar}
            ranges_pub.put(schemas.canonical_json(schemas.validate("sensor_ranges", ranges)))
            truth_pub.put(schemas.canonical_json({"stamp_ns": stamp, "seq": i, "x": 0.15, "y": 0.1 + 0.001 * i,
                                                  "heading": 1.57, "collisions": 0, "exited": False}))
            other_pub.put(schemas.canonical_json(dict(ranges, ir_fl=9.0)))
            sent[stamp] = ranges
            if i % 20 == 10:  # refused with its reason (once per key), never the end of the view
                ranges_pub.put(b"[" * 5000)
            i += 1
            time.sleep(0.02)
        stdout, stderr = view.communicate()
    finally:
        session.close()
    assert view.returncode == 0, stderr
    assert "hexwire view: hex/hex1/sensor/ranges: not shown: refused a sensor_ranges payload (too_deep)" in stderr, stderr
    assert stderr.count("not shown") == 1, stderr  # logged once per key and reason in a few seconds
    assert "messages from hex/hex1/**" in stdout
    rows, static, data = rrd_rows(out)
    got = data["/ranges/lidar"]
    assert len(got) >= 20, f"only {len(got)} of {len(sent)} range messages logged"
    assert all(d["Scalars:scalars"][0] == sent[d["stamp"]]["lidar"] for d in got)
    seen = [d["stamp"] for d in data["/ranges/ir_fl"]]
    assert seen == sorted(seen) and len(seen) == rows["/ranges/ir_fl"]
    assert all(d["Scalars:scalars"][0] == 0.3 for d in data["/ranges/ir_fl"])  # never hex2's
    assert rows["/ranges/lidar"] == sum(sent[s]["lidar"] is not None for s in seen)
    assert rows["/world/robot"] >= 20 and static["/world/path"] and static["/world/maze"]
    assert "analytics" not in stderr.lower()
