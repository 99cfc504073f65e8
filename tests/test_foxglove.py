"""The Foxglove channels of every recording (record/foxglove.py, mcap_log.py): the pure mapping,
and recordings read back with Foxglove's own reader (the mcap package with its protobuf decoder)
against the foxglove-sdk's schemas."""

import io
import json
import math
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import foxglove as sdk
import foxglove.messages as fm
import pytest
from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from zenoh_helpers import use_private_hub, wait_for

from hexwire import schemas
from hexwire.ranges import LIDAR_NO_RETURN_M
from hexwire.record import foxglove, foxglove_protobuf
from hexwire.record import recorder as record
from hexwire.record.cli import shipped_maze_walls
from hexwire.record.mcap_log import VIEW_BURST, VIEW_RATE_HZ, McapLog
from hexwire.record.recording import load
from hexwire.record.recover import recover
from hexwire.maze import MAZES_DIR
from hexwire.maze import load as load_maze
from hexwire.zsession import open_session

ROOT = Path(__file__).resolve().parent.parent
SDK_SCHEMAS = {m.get_schema().name: m.get_schema() for m in (fm.SceneUpdate, fm.FrameTransform)}
T0 = 1_767_225_600 * 10**9


def decode(msg):
    """An SDK message as protobuf, through the SDK's own schema (what a Foxglove reader does)."""
    s = msg.get_schema()
    return DecoderFactory().decoder_for("protobuf", Schema(id=1, name=s.name, encoding=s.encoding, data=s.data))(msg.encode())


def truth(x, y, heading, t=0):
    return {"stamp_ns": t, "seq": 0, "x": x, "y": y, "heading": heading, "collisions": 0, "exited": False}


def ranges(**values):
    base = {k: None for k in foxglove.RANGES}
    base.update(values)
    return dict(base, stamp_ns=0, seq=0)


def test_the_pose_is_a_transform_from_world_to_base_link():
    d = decode(foxglove.transform(truth(1.2, 0.4, math.pi / 2), T0 + 5))
    assert (d.parent_frame_id, d.child_frame_id) == ("world", "base_link")
    assert (d.translation.x, d.translation.y, d.translation.z) == (1.2, 0.4, 0.0)
    assert d.rotation.z == pytest.approx(math.sin(math.pi / 4)) and d.rotation.w == pytest.approx(math.cos(math.pi / 4))
    assert (d.timestamp.seconds, d.timestamp.nanos) == (1_767_225_600, 5)


def test_rays_start_at_the_mountings_of_robot_json_and_null_ranges_give_none():
    mounts = foxglove.mounts()
    sensors = schemas.load("robot.json")["sensors"]
    ends = foxglove.ray_ends(ranges(ir_fl=0.3, ir_br=0.25, ir_down=0.06, lidar=1.5), mounts)
    assert set(ends) == {"ir_fl", "ir_br", "ir_down", "lidar"}
    (sx, sy, _), (ex, ey, _) = ends["ir_fl"]
    assert (sx, sy) == (sensors["ir"]["fl"]["x"], sensors["ir"]["fl"]["y"])
    assert (ex, ey) == pytest.approx((0.07, 0.08 + 0.3))   # fl looks left (+y)
    assert ends["ir_br"][1][:2] == pytest.approx((-0.07, -0.08 - 0.25))  # br looks right
    assert ends["lidar"][1][:2] == pytest.approx((0.10 + 1.5, 0.0))
    start, end = ends["ir_down"]  # the down IR looks ahead and down from its height standing
    down, standing = sensors["ir"]["down"], -schemas.load("robot.json")["legs"]["grounded_height"]
    assert start == (down["x"], 0.0, standing + down["z"])
    ahead, drop = 0.06 * math.cos(down["pitch"]), 0.06 * math.sin(down["pitch"])
    assert end == pytest.approx((down["x"] + ahead, 0.0, start[2] - drop), abs=1e-4)
    floor = foxglove.ray_ends(ranges(ir_down=start[2] / math.sin(down["pitch"])), mounts)["ir_down"][1]
    assert floor[2] == pytest.approx(0.0, abs=1e-4)  # a reading of the floor ends on it
    d = decode(foxglove.rays(ranges(ir_fl=0.3), T0, mounts))
    (entity,) = d.entities
    assert (entity.frame_id, entity.id, entity.frame_locked, len(entity.lines)) == ("base_link", "rays", True, 1)
    assert foxglove.ray_ends(ranges(ir_fl=float("nan"), ir_fr=True), mounts) == {}


def test_the_scene_has_the_walls_only_when_the_maze_is_known():
    maze = load_maze(MAZES_DIR / "l-turn.maze")
    footprint = schemas.load("robot.json")["body"]["footprint"]
    with_walls = decode(foxglove.scene(T0, maze.segments, footprint))
    assert [e.id for e in with_walls.entities] == ["maze", "robot"]
    walls = with_walls.entities[0]
    assert walls.frame_id == "world" and len(walls.cubes) == len(maze.segments)
    x0, y0, x1, y1 = maze.segments[0]
    cube = walls.cubes[0]
    assert (cube.pose.position.x, cube.pose.position.y) == pytest.approx(((x0 + x1) / 2, (y0 + y1) / 2))
    assert cube.size.x == pytest.approx(math.hypot(x1 - x0, y1 - y0) + foxglove.WALL_THICKNESS_M)
    robot = with_walls.entities[1]
    assert robot.frame_id == "base_link" and robot.frame_locked and len(robot.lines[0].points) == len(footprint)
    assert [e.id for e in decode(foxglove.scene(T0, None, footprint)).entities] == ["robot"]


def test_the_mapper_sends_the_scene_first_and_again_every_few_seconds():
    m = foxglove.Mapper(walls=None)
    first = m.map("sim_truth", "hex1", truth(0.4, 0.4, 0.0), T0)
    assert [t for t, _ in first] == ["/foxglove/hex1/scene", "/foxglove/hex1/tf"]
    assert [t for t, _ in m.map("sensor_ranges", "hex1", ranges(lidar=1.0), T0 + 1)] == ["/foxglove/hex1/rays"]
    assert m.map("brain_decision", "hex1", {"decision": "x"}, T0 + 2) == []
    later = m.map("brain_decision", "hex1", {}, T0 + foxglove.SCENE_EVERY_NS)
    assert [t for t, _ in later] == ["/foxglove/hex1/scene"]
    assert [t for t, _ in m.map("mode", "hex2", {}, T0 + 3)] == ["/foxglove/hex2/scene"]  # per robot


@pytest.mark.parametrize("bad", [{"x": 1.0}, {"x": "a", "y": 0, "heading": 0}, {"x": 1e400, "y": [], "heading": 0}])
def test_a_malformed_message_maps_to_nothing(bad):
    m = foxglove.Mapper()
    m.map("mode", "hex1", {}, T0)  # the scene is out of the way
    assert m.map("sim_truth", "hex1", bad, T0 + 1) == []
    assert m.map("sensor_ranges", "hex1", {"lidar": "far"}, T0 + 1)[0][0] == "/foxglove/hex1/rays"  # no ray


def _generated_ranges(rng):
    values = [None, True, False, "far", float("nan"), float("inf"), 0, 0.0, -0.0, 1, -3, 1e300, 0.05, 0.05001,
              LIDAR_NO_RETURN_M, 0.13, 2.7]
    out = {}
    for name in foxglove.RANGES:
        c = rng.random()
        if c < 0.3:
            out[name] = rng.choice(values)
        elif c < 0.6:
            out[name] = round(rng.uniform(-1, 5), 2)   # centimetres, as the edge sends them
        elif c < 0.9:
            out[name] = rng.uniform(-1, 5)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_the_rays_and_transforms_as_bytes_are_the_sdks_own_encoding(seed):
    """foxglove_protobuf (what the recorder writes, without the SDK's objects) against the SDK's
    encode() of foxglove.rays and foxglove.transform: nulls, booleans, strings, non-finite and
    negative ranges, -0.0, whole numbers, values seen again (its cache), times at second boundaries
    and at the Timestamp's 32-bit limit (where both refuse with OverflowError)."""
    import random

    rng = random.Random(seed)
    mounts = foxglove.mounts()
    rays = foxglove_protobuf.Rays(mounts)
    times = [0, 1, 10**9, 10**9 - 1, 2**32 * 10**9 - 1, T0, T0 + 999_999_999]
    for i in range(3000):
        t = times[i] if i < len(times) else rng.randrange(0, 2**32 * 10**9)
        r = _generated_ranges(rng)
        assert rays.encode(r, t) == foxglove.rays(r, t, mounts).encode(), (r, t)
        assert rays.encode(r, t) == foxglove.rays(r, t, mounts).encode(), (r, t)  # the second time from the cache
        tr = {"x": rng.choice([0, 0.0, -0.0, 3, rng.uniform(-5, 5)]), "y": rng.uniform(-5, 5),
              "heading": rng.choice([0.0, math.pi, -math.pi / 2, rng.uniform(-10, 10), 7])}
        assert foxglove_protobuf.transform(tr, t) == foxglove.transform(tr, t).encode(), (tr, t)
    for t in (2**32 * 10**9, -1):
        for fn in (lambda: foxglove.rays({}, t, mounts), lambda: rays.encode({}, t),
                   lambda: foxglove.transform(truth(0, 0, 0), t), lambda: foxglove_protobuf.transform(truth(0, 0, 0), t)):
            with pytest.raises(OverflowError):
                fn()


def test_the_encoded_mapper_gives_what_the_mapper_gives_encoded():
    """foxglove_protobuf.Mapper.encoded, message by message, equals foxglove.Mapper.map with each
    message's encode() and class: the scene's schedule per robot, malformed messages, other keys."""
    import random

    rng = random.Random(5)
    walls = load_maze(MAZES_DIR / "l-turn.maze").segments
    objects, encoded = foxglove.Mapper(walls), foxglove_protobuf.Mapper(walls)
    t = T0
    for _ in range(2000):
        t += rng.randrange(0, 2 * 10**9)
        name = rng.choice(["sim_truth", "sensor_ranges", "mode", "brain_decision"])
        robot = rng.choice(["hex1", "hex2", None])
        if name == "sim_truth":
            message = rng.choice([truth(rng.uniform(0, 2), rng.uniform(0, 2), rng.uniform(-4, 4)), {"x": 1.0}, {"x": "a", "y": 0, "heading": 0}])
        elif name == "sensor_ranges":
            message = _generated_ranges(rng)
        else:
            message = rng.choice([{}, None])
        want = [(topic, type(m), m.encode()) for topic, m in objects.map(name, robot, message, t)]
        assert encoded.encoded(name, robot, message, t) == want, (name, robot, message, t)


def foxglove_messages(data: bytes):
    """(topic, schema name, log time, decoded, raw bytes) of every Foxglove message, checked against
    the SDK's schemas: the file's schema is the SDK's, the message decodes and encodes back to the
    same bytes (no unknown or malformed field)."""
    reader = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    summary = reader.get_summary()
    topics = [c.topic for c in summary.channels.values() if foxglove.is_foxglove_topic(c.topic)]
    for c in summary.channels.values():
        if c.topic in topics:
            s = summary.schemas[c.schema_id]
            assert c.message_encoding == "protobuf" and s.encoding == "protobuf"
            assert s.data == SDK_SCHEMAS[s.name].data, f"{c.topic}: not the foxglove-sdk's schema of {s.name}"
    out = []
    for schema, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
        assert decoded.DESCRIPTOR.full_name == schema.name
        assert decoded.SerializeToString() == message.data
        out.append((channel.topic, schema.name, message.log_time, decoded, message.data))
    return out


def test_a_log_writes_the_foxglove_channels_beside_ours_and_readers_ignore_them(tmp_path):
    maze = load_maze(MAZES_DIR / "corridor.maze")
    path = tmp_path / "f.mcap"
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1"}, walls=maze.segments)
        log.write("hex/hex1/sim/truth", schemas.canonical_json(truth(0.4, 0.4, 0.5, 1)), T0 + 1)
        log.write("hex/hex1/sensor/ranges", schemas.canonical_json(ranges(ir_fl=0.3, lidar=2.0)), T0 + 2)
        log.write("hex/hex1/sim/truth", b"[1]", T0 + 3)  # refused: raw, and nothing for Foxglove
        log.finish()
    assert log.messages == 3 and log.foxglove_messages == 3
    got = foxglove_messages(path.read_bytes())
    assert [(t, s, lt) for t, s, lt, _, _ in got] == [
        ("/foxglove/hex1/scene", "foxglove.SceneUpdate", T0 + 1), ("/foxglove/hex1/tf", "foxglove.FrameTransform", T0 + 1),
        ("/foxglove/hex1/rays", "foxglove.SceneUpdate", T0 + 2)]
    assert len(got[0][3].entities[0].cubes) == len(maze.segments)
    rec = load(str(path))
    assert [r.key for r in rec.records] == ["hex/hex1/sim/truth", "hex/hex1/sensor/ranges"]
    assert [r.key for r in rec.refused] == ["hex/hex1/sim/truth"]


def test_no_foxglove_channels_when_turned_off():
    buf = io.BytesIO()
    log = McapLog(buf, {}, foxglove_on=False)
    log.write("hex/hex1/sim/truth", schemas.canonical_json(truth(0.4, 0.4, 0.5)), T0)
    log.finish()
    assert foxglove_messages(buf.getvalue()) == [] and log.foxglove_messages == 0


@pytest.mark.parametrize("name", ["corridor", "l-turn"])
def test_the_golden_recordings_have_valid_foxglove_channels_that_follow_the_truth(name):
    path = ROOT / "recordings" / f"{name}.mcap"
    got = foxglove_messages(path.read_bytes())
    counts = Counter((t, s) for t, s, _, _, _ in got)
    assert set(counts) == {("/foxglove/hex1/scene", "foxglove.SceneUpdate"), ("/foxglove/hex1/tf", "foxglove.FrameTransform"),
                           ("/foxglove/hex1/rays", "foxglove.SceneUpdate")}
    rec = load(str(path))
    truths = {r.log_time_ns: r.message for r in rec.records if r.name == "sim_truth"}
    tfs = [(lt, d) for t, _, lt, d, _ in got if t.endswith("/tf")]
    assert len(tfs) == len(truths)
    for lt, d in tfs:
        assert (d.translation.x, d.translation.y) == (truths[lt]["x"], truths[lt]["y"])
        assert 2 * math.atan2(d.rotation.z, d.rotation.w) == pytest.approx(truths[lt]["heading"])
    scene = next(d for t, _, _, d, _ in got if t.endswith("/scene"))
    assert len(scene.entities[0].cubes) == len(load_maze(MAZES_DIR / f"{name}.maze").segments)
    assert counts[("/foxglove/hex1/rays", "foxglove.SceneUpdate")] == sum(r.name == "sensor_ranges" for r in rec.records)


LAYOUT = ROOT / "ops-console" / "foxglove" / "hexwire-layout.json"


def _panels(node):
    return [node] if isinstance(node, str) else _panels(node["first"]) + _panels(node["second"])


def _field_in_schema(schema: dict, path: list[str]) -> bool:
    for part in path:
        props = schema.get("properties", {})
        if part not in props:
            return False
        schema = props[part]
    return schema.get("type") in ("number", "integer") or "number" in schema.get("type", [])


def test_the_shipped_layout_shows_the_maze_and_robot_and_plots_fields_that_exist():
    layout = json.loads(LAYOUT.read_text())
    panels = _panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    (three_d,) = [p for p in panels if p.startswith("3D!")]
    config = layout["configById"][three_d]
    assert config["followTf"] == foxglove.BASE_LINK
    assert set(config["topics"]) == {foxglove.topic("hex1", t) for t in ("scene", "tf", "rays")}
    plotted = {}
    for p in panels:
        for path in layout["configById"][p].get("paths", []):
            m = re.fullmatch(r'"([^"]+)"\.([\w.]+)', path["value"])
            assert m, path["value"]
            found = schemas.match_key(m.group(1))
            assert found and found[1]["robot"] == "hex1", path["value"]
            schema = schemas.load(found[0]["schema"])
            assert _field_in_schema(schema, m.group(2).split(".")), f"{path['value']}: not a number in {found[0]['schema']}"
            plotted.setdefault(found[0]["name"], set()).add(m.group(2))
    assert plotted["sensor_ranges"] == set(foxglove.RANGES)
    assert {"offset_m", "heading_rad", "offset_terms.p", "heading_terms.p"} <= plotted["brain_regulation"]


def test_hexwire_record_finds_the_walls_of_a_shipped_maze_by_name():
    walls, said = shipped_maze_walls("l-turn")
    assert walls == load_maze(MAZES_DIR / "l-turn.maze").segments and "l-turn.maze" in said
    for name in (None, "no-such-maze", "../mazes/l-turn"):
        walls, said = shipped_maze_walls(name)
        assert walls is None and "no walls" in said


def test_hexwire_record_writes_the_walls_of_the_maze_its_meta_names(tmp_path, monkeypatch):
    use_private_hub(monkeypatch)
    out = tmp_path / "run.mcap"
    tool = str(Path(sys.executable).parent / "hexwire")
    proc = subprocess.Popen([tool, "record", "--out", str(out), "--meta", "maze=corridor"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    session = open_session()
    try:
        wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)), what="recorder")
        for i in range(20):
            session.put("hex/hex1/sim/truth", schemas.canonical_json(truth(0.4, 0.4 + 0.01 * i, 0.0, i * 50_000_000)))
        wait_for(lambda: out.exists() and out.stat().st_size > 0, what="file")
        time.sleep(1.0)
    finally:
        session.close()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0 and "the walls of corridor.maze" in err
    got = foxglove_messages(out.read_bytes())
    scene = next(d for t, _, _, d, _ in got if t == "/foxglove/hex1/scene")
    assert [e.id for e in scene.entities] == ["maze", "robot"]
    assert len(scene.entities[0].cubes) == len(load_maze(MAZES_DIR / "corridor.maze").segments)
    assert [round(d.translation.y, 2) for t, _, _, d, _ in got if t.endswith("/tf")] == [
        round(0.4 + 0.01 * i, 2) for i in range(20)]


def test_a_flood_keeps_every_message_and_its_views_at_their_rate_by_the_stamps(tmp_path):
    """One key at far beyond a live run's rate: its JSON channel has every message, its Foxglove
    views a burst and then VIEW_RATE_HZ of the messages' stamps, and the file says how many went
    without; a burst whose stamps are 40 ms apart (a link back after a stall) keeps every view."""
    path = tmp_path / "flood.mcap"
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1"})
        for i in range(1000):  # stamps 1 ms apart: 1000 messages in a second, received at once
            log.write("hex/hex1/sim/truth", schemas.canonical_json(truth(0.4, 0.5, 0.0, i * 1_000_000)), T0 + i * 1000)
        for i in range(100):  # stamps 40 ms apart, received at once
            log.write("hex/hex1/sensor/ranges", schemas.canonical_json(dict(ranges(lidar=1.0), stamp_ns=i * 40_000_000)), T0)
        log.finish()
    assert log.messages == 1100
    got = foxglove_messages(path.read_bytes())
    views = int(VIEW_BURST + 999 * 1_000_000 * VIEW_RATE_HZ / 1e9)
    assert len([m for m in got if m[0].endswith("/tf")]) == views
    assert len([m for m in got if m[0].endswith("/rays")]) == 100
    meta = {m.name: m.metadata for m in make_reader(open(path, "rb")).iter_metadata()}
    assert meta["hexwire_foxglove_thinned"] == {"hex/hex1/sim/truth": str(1000 - views)}


def test_recovery_counts_our_messages_only_and_makes_the_foxglove_ones_of_the_journal_again(tmp_path):
    rec = record.Recorder(str(tmp_path / "a.mcap"), {"robot": "hex1"}, say=lambda _l: None)
    t0 = T0
    for i in range(300):  # 5 ms apart: the chunk is closed once, at 1 s (i = 200); each truth has a transform
        t = t0 + i * 5_000_000
        rec.write("hex/hex1/sim/truth", schemas.canonical_json(truth(0.4, 0.4, 0.001 * i, i * 5_000_000)), t)
        rec.tick(t)
    broken = tmp_path / "k.mcap"
    broken.write_bytes((tmp_path / "a.mcap").read_bytes())
    (tmp_path / "k.mcap.journal").write_bytes((tmp_path / "a.mcap.journal").read_bytes())
    result = recover(str(broken), str(tmp_path / "fixed.mcap"))
    assert (result.messages, result.from_journal, result.missing) == (300, 99, 0)
    rec.close()
    data = (tmp_path / "fixed.mcap").read_bytes()
    tfs = [d for t, _, _, d, _ in foxglove_messages(data) if t.endswith("/tf")]
    assert [round(2 * math.atan2(d.rotation.z, d.rotation.w), 6) for d in tfs] == [round(0.001 * i, 6) for i in range(300)]
    assert [r.message["stamp_ns"] for r in load(str(tmp_path / "fixed.mcap")).records] == [
        i * 5_000_000 for i in range(300)]


def test_our_foxglove_channels_are_written_as_the_sdks_own_mcap_writer_writes_them(tmp_path):
    """The SDK's MCAPWriter (foxglove.open_mcap) and McapLog: the same message encoding, schema name,
    schema encoding and schema bytes per Foxglove schema, and the same message bytes."""
    walls = [(0.0, 0.0, 0.8, 0.0)]
    footprint = [tuple(p) for p in schemas.load("robot.json")["body"]["footprint"]]
    context = sdk.Context()
    writer = sdk.open_mcap(str(tmp_path / "sdk.mcap"), context=context)
    SceneUpdateChannel("/scene", context=context).log(foxglove.scene(T0, walls, footprint), log_time=T0)
    FrameTransformChannel("/tf", context=context).log(foxglove.transform(truth(0.4, 0.4, 1.0), T0), log_time=T0)
    writer.close()
    with open(tmp_path / "ours.mcap", "wb") as f:
        log = McapLog(f, {}, walls=walls)
        log.write("hex/hex1/sim/truth", schemas.canonical_json(truth(0.4, 0.4, 1.0)), T0)
        log.finish()

    def contents(path):
        with open(path, "rb") as f:
            return {s.name: (c.message_encoding, s.encoding, s.data, m.data)
                    for s, c, m in make_reader(f).iter_messages() if s is not None and s.name.startswith("foxglove.")}

    theirs, ours = contents(tmp_path / "sdk.mcap"), contents(tmp_path / "ours.mcap")
    assert set(theirs) == set(ours) == {"foxglove.SceneUpdate", "foxglove.FrameTransform"}
    assert theirs == ours
