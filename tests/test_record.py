"""The recorder: MCAP layout, a real zenoh recording session, clean stop, kill -9 and recovery."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh
from mcap.reader import make_reader

from hexwire import schemas
from hexwire.record import mcap_log
from hexwire.record.foxglove import is_foxglove_topic
from hexwire.record import recorder as record
from hexwire.record.mcap_log import McapLog
from hexwire.record.recover import recover
from hexwire.zsession import open_session

from zenoh_helpers import use_private_hub, wait_for

TOOL = str(Path(sys.executable).parent / "hexwire")
RERUN = str(Path(sys.executable).parent / "rerun")
RERUN_ENV = {"RERUN_ANALYTICS": "false", "PATH": "/usr/bin:/bin"}


def walk(seq, stamp):
    return {"stamp_ns": stamp, "seq": seq, "x": 0.5, "y": 0.0, "rotation": 0.1, "source": "console"}


def read_all(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [(c.topic, m.log_time, m.publish_time, m.sequence, json.loads(m.data))
                for _, c, m in reader.iter_messages() if not is_foxglove_topic(c.topic)]  # test_foxglove.py reads those
        meta = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
    return summary, msgs, meta


def test_mcap_layout(tmp_path):
    path = tmp_path / "a.mcap"
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1", "maze": "corridor"})
        for i in range(5):
            log.write("hex/hex1/cmd/walk", json.dumps(walk(i, 1000 + i)).encode(), 5_000 + i)
        log.write("hex/hex1/sim/truth", json.dumps({"stamp_ns": 7, "seq": 0, "x": 1.0, "y": 0.4, "heading": 0.0,
                                                     "collisions": 0, "exited": False}).encode(), 9_000)
        log.write("other/key", b'{"a": 1}', 9_500)
        log.finish()
    summary, msgs, meta = read_all(path)
    assert meta["hexwire"]["maze"] == "corridor"
    topics = {c.topic: c for c in summary.channels.values()}
    assert set(topics) == {"hex/hex1/cmd/walk", "hex/hex1/sim/truth", "other/key",
                           "/foxglove/hex1/scene", "/foxglove/hex1/tf"}  # beside ours, for Foxglove (test_foxglove.py)
    assert {t for t, c in topics.items() if c.message_encoding == "protobuf"} == {"/foxglove/hex1/scene", "/foxglove/hex1/tf"}
    topics = {t: c for t, c in topics.items() if not is_foxglove_topic(t)}
    walk_schema = summary.schemas[topics["hex/hex1/cmd/walk"].schema_id]
    assert walk_schema.encoding == "jsonschema" and walk_schema.name == "hexwire.cmd_walk"
    assert json.loads(walk_schema.data) == schemas.load("zenoh/cmd_walk.schema.json")
    assert topics["other/key"].schema_id == 0
    assert all(c.message_encoding == "json" for c in topics.values())
    walks = [m for m in msgs if m[0] == "hex/hex1/cmd/walk"]
    assert [(m[1], m[2], m[3]) for m in walks] == [(5_000 + i, 1000 + i, i) for i in range(5)]
    assert any(c.compression == "zstd" for c in summary.chunk_indexes)


def start_recorder(out, *extra):
    return subprocess.Popen([TOOL, "record", "--out", str(out), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def publish_walks(session, n, robot="hex1"):
    pub = session.declare_publisher(schemas.key("cmd_walk", robot))
    for i in range(n):
        pub.put(json.dumps(walk(i, 10_000 + i)))
    return pub


def wait_recording(proc):
    wait_for(lambda: proc.poll() is not None or "->" in (proc.stderr.readline() or ""), what="recorder start")


@pytest.fixture
def session(monkeypatch):
    use_private_hub(monkeypatch)
    s = open_session()
    yield s
    s.close()


def test_record_over_zenoh_and_stop_cleanly(tmp_path, session):
    out = tmp_path / "run.mcap"
    proc = start_recorder(out, "--meta", "maze=corridor")
    wait_recording(proc)
    # the recorder announces itself: wait until its liveliness token is seen, then publish
    wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)), what="recorder token")
    publish_walks(session, 200)
    wait_for(lambda: out.exists() and out.stat().st_size > 0, what="file")
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0
    assert json.loads(stdout.strip().splitlines()[-1])["messages"] >= 200
    summary, msgs, meta = read_all(out)
    walks = [m for m in msgs if m[0] == "hex/hex1/cmd/walk"]
    assert [m[3] for m in walks] == list(range(200))
    assert meta["hexwire"]["maze"] == "corridor" and meta["hexwire"]["robot"] == "hex1"


def test_kill_9_then_recover_keeps_every_flushed_message(tmp_path, session):
    out = tmp_path / "broken.mcap"
    proc = start_recorder(out)
    wait_recording(proc)
    wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)), what="recorder token")
    publish_walks(session, 300)
    time.sleep(2.5)  # more than one flush period
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    with pytest.raises(Exception):
        read_all(out)  # never finished: no summary, the seeking reader refuses it
    fixed = tmp_path / "fixed.mcap"
    result = recover(str(out), str(fixed))
    assert result.messages >= 300
    _, msgs, _ = read_all(fixed)
    assert [m[3] for m in msgs if m[0] == "hex/hex1/cmd/walk"] == list(range(300))


def test_truncated_file_gives_clear_error_then_recovers(tmp_path):
    path = tmp_path / "full.mcap"
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1"})
        for i in range(2000):
            log.write("hex/hex1/cmd/walk", json.dumps(walk(i, i)).encode(), 1_000 + i)
            if i % 500 == 499:
                log.flush()
        log.finish()
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    r = subprocess.run([TOOL, "record", "--recover", str(cut), str(tmp_path / "ok.mcap")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["stopped_by"] != "end of file"  # the tail was cut mid-record, and it says how
    assert 1000 <= report["recovered_messages"] < 2000
    _, msgs, _ = read_all(tmp_path / "ok.mcap")
    assert [m[3] for m in msgs] == list(range(report["recovered_messages"]))
    missing = subprocess.run([TOOL, "record", "--recover", str(tmp_path / "nope.mcap"), "x"], capture_output=True, text=True)
    assert missing.returncode == 1 and "no such file" in missing.stderr


@pytest.mark.parametrize("content", [b"hello, not a recording", b"", b"\x89MCA"], ids=["text", "empty", "short"])
def test_recover_refuses_a_file_that_is_not_mcap(tmp_path, content):
    bad, out = tmp_path / "notes.mcap", tmp_path / "out.mcap"
    bad.write_bytes(content)
    r = subprocess.run([TOOL, "record", "--recover", str(bad), str(out)], capture_output=True, text=True)
    assert r.returncode == 1, r.stdout + r.stderr
    assert f"{bad}: not an MCAP file" in r.stderr and "nothing to recover" in r.stderr
    assert r.stdout == "" and not out.exists()  # no report, no empty recording made from it


BAD_PAYLOADS = {  # reason -> a payload hexwire.payload refuses for it (or that is JSON but no object)
    "too_deep": b"[" * 1000,
    "not_utf8": b'{"x": "\xff\xfe"}',
    "non_finite": b'{"stamp_ns": 1, "x": NaN}',
    "number_too_long": b'{"x": ' + b"9" * 40 + b"}",
    "out_of_range": b'{"x": 9223372036854775808}',
    "duplicate_field": b'{"x": 1, "x": 2}',
    "not_json": b"walk forward please",
    "too_large": b'{"pad": "' + b"x" * 1_000_000 + b'"}',
    "not_object": b"[1, 2, 3]",
}


def test_refused_payloads_are_kept_raw_on_a_channel_per_key_and_reason(tmp_path):
    from hexwire.record.recording import load

    assert set(BAD_PAYLOADS) == set(mcap_log.RAW_REASONS)
    path = tmp_path / "bad.mcap"
    off_schema = b'{"stamp_ns": 5, "seq": 1, "hello": "not a walk"}'
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1"})
        assert log.write("hex/hex1/cmd/walk", json.dumps(walk(0, 1000)).encode(), 10) is None
        for i, (reason, data) in enumerate(BAD_PAYLOADS.items()):
            refused = log.write("hex/hex1/cmd/walk", data, 20 + i)
            assert refused is not None and refused[0] == reason, (reason, refused)
        assert log.write("hex/hex1/cmd/walk", off_schema, 40) is None  # a JSON object: kept on the JSON channel
        assert log.write("hex/hex1/brain/decision", b"[", 41) == ("not_json", refused_detail(b"["))
        log.finish()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        raw = {c.topic: c for c in summary.channels.values() if c.message_encoding == mcap_log.RAW_ENCODING}
        data = {c.topic: bytes(m.data) for _, c, m in reader.iter_messages() if c.message_encoding != "json"}
        meta = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
    for reason, payload in BAD_PAYLOADS.items():
        topic = f"hexwire/refused/hex/hex1/cmd/walk/{reason}"
        assert raw[topic].metadata == {"key": "hex/hex1/cmd/walk", "reason": reason} and raw[topic].schema_id == 0
        assert data[topic] == payload  # byte for byte
    assert meta["hexwire_refused"] == {**{f"hex/hex1/cmd/walk {r}": "1" for r in BAD_PAYLOADS},
                                       "hex/hex1/brain/decision not_json": "1"}
    rec = load(str(path))  # the readers' view: the JSON channels; the raw payloads aside, by key and reason
    assert [r.message.get("seq") for r in rec.records] == [0, 1]
    assert [(r.key, r.name, r.refused, r.data) for r in rec.refused] == (
        [("hex/hex1/cmd/walk", "cmd_walk", reason, p) for reason, p in BAD_PAYLOADS.items()]
        + [("hex/hex1/brain/decision", "brain_decision", "not_json", b"[")])
    assert all(r.message is None for r in rec.refused)
    check = subprocess.run([RERUN, "mcap", "check", str(path)], capture_output=True, text=True, env=RERUN_ENV)
    assert check.returncode == 0, check.stdout + check.stderr


def refused_detail(data):
    from hexwire import payload

    with pytest.raises(payload.PayloadError) as exc:
        payload.parse(data)
    return exc.value.detail


def test_the_inbox_is_bounded_in_messages_and_bytes_and_counts_what_it_drops():
    inbox = record.Inbox(max_messages=3, max_bytes=1000)
    copied = []

    def offer(size):
        return inbox.offer("k", size, lambda: copied.append(size) or b"x" * size, 0)

    assert [offer(400), offer(400), offer(400)] == [True, True, False]  # 1200 bytes would not fit
    assert offer(2_000_000) is False            # a huge payload is never even copied out of zenoh
    assert copied == [400, 400] and (inbox.dropped, inbox.dropped_bytes) == (2, 2_000_400)
    assert offer(100) and not offer(1)          # three messages: full by count
    assert inbox.take(0)[1] == b"x" * 400
    assert offer(100)                           # room again
    assert [len(inbox.take(0)[1]) for _ in range(3)] == [400, 100, 100]
    assert inbox.take(0.01) is None and inbox.dropped == 3


def test_the_inbox_pulls_a_subscribers_samples_within_the_same_bounds(session):
    """The recorder's inbox pulls zenoh's samples itself (a FifoChannel, no callback thread): the
    same bounds in messages and bytes, the drops counted with their bytes, nothing lost after the
    subscriber is undeclared but what it held still taken."""
    key = schemas.key("cmd_walk", "hex1")
    sub = session.declare_subscriber(key, zenoh.handlers.FifoChannel(record.PULL_FIFO))
    inbox = record.Inbox(max_messages=3, max_bytes=1000, subscriber=sub)
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    for size in (400, 400, 400, 100, 2000):
        pub.put(b"x" * size)
    batch = []
    wait_for(lambda: batch.extend(inbox.take_batch(0.05)) or inbox.dropped + len(batch) == 5, what="five samples")
    assert [len(p) for _, p, _ in batch] == [400, 400, 100] and {k for k, _, _ in batch} == {key}
    assert (inbox.dropped, inbox.dropped_bytes) == (2, 2400)   # 1200 bytes would not fit; then full
    pub.put(b"y" * 900)
    pub.put(b"z")
    sub.undeclare()
    later = []
    wait_for(lambda: later.extend(inbox.take_batch(0.05)) or len(later) == 2, what="what zenoh held")
    assert [p for _, p, _ in later] == [b"y" * 900, b"z"] and inbox.take_batch(0) == []


def test_the_recorder_survives_bad_payloads_and_reports_them(tmp_path, session):
    from hexwire.record.recording import load

    out, status = tmp_path / "run.mcap", tmp_path / "status.json"
    proc = start_recorder(out, "--status", str(status))
    wait_recording(proc)
    wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)), what="recorder token")
    # BLOCK, and a matched subscriber first: on a loaded machine a dropped or unrouted put is the test's loss, not the recorder's
    pub = session.declare_publisher(schemas.key("cmd_walk", "hex1"), congestion_control=zenoh.CongestionControl.BLOCK)
    wait_for(lambda: pub.matching_status.matching, what="the recorder's subscriber matched")
    pub.put(json.dumps(walk(0, 1)))
    for _ in range(50):                 # a flood of one bad kind: counted every time, logged once
        pub.put(BAD_PAYLOADS["too_deep"])
    pub.put(BAD_PAYLOADS["too_large"])
    pub.put(b"\xff")
    pub.put(json.dumps(walk(1, 2)))
    time.sleep(1.0)
    assert proc.poll() is None, proc.stderr.read()
    read_status = lambda: json.loads(status.read_text()) if status.exists() else {}  # replaced whole, never half
    try:
        wait_for(lambda: read_status().get("messages") == 54, timeout=20.0, what="the status file saying 54 messages")
    except AssertionError as exc:
        raise AssertionError(f"{exc}; it says {read_status()}") from None
    first = read_status()
    assert first["refused"]["hex/hex1/cmd/walk.too_deep"] == 50 and first["files"] == [str(out)]
    wait_for(lambda: read_status()["stamp_ns"] > first["stamp_ns"], what="the status rewritten")
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stderr
    result = json.loads(stdout.strip().splitlines()[-1])
    assert result["refused"] == {"hex/hex1/cmd/walk.too_deep": 50, "hex/hex1/cmd/walk.too_large": 1,
                                 "hex/hex1/cmd/walk.not_utf8": 1}
    assert result["dropped"] == 0 and result["messages"] == 54
    lines = [line for line in stderr.splitlines() if "refused a hex/hex1/cmd/walk payload" in line]
    assert len(lines) == 3, stderr      # one per key and reason, not 52
    assert any("(too_deep): nested 1000 deep" in line and "hexwire/refused/hex/hex1/cmd/walk/too_deep" in line
               for line in lines), lines
    rec = load(str(out))
    assert [r.message["seq"] for r in rec.records if r.name == "cmd_walk"] == [0, 1]
    assert [r.refused for r in rec.refused].count("too_deep") == 50
    assert not (tmp_path / "run.mcap.journal").exists()  # a finished file leaves no journal


def _publish_at(pub, rate_hz, stop, sent):
    period = 1.0 / rate_hz
    start = time.monotonic()
    i = 0
    while not stop.is_set():
        delay = start + i * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.time_ns()
        pub.put(json.dumps(walk(i, now)))
        sent.append(now)
        i += 1


def test_kill_9_at_200_messages_a_second_loses_at_most_a_tenth_of_a_second(tmp_path, session):
    """6 trials: `hexwire record` as a process, a publisher at 200 msg/s whose stamp_ns is the send
    time, kill -9 at a seeded random moment, --recover, then the last recovered message must have
    been sent at most 0.1 s before the kill, with none missing before it, in a valid MCAP file."""
    import random
    import threading

    rng = random.Random(11)
    pub = session.declare_publisher(schemas.key("cmd_walk", "hex1"))
    figures = []
    for trial in range(6):
        out = tmp_path / f"t{trial}.mcap"
        proc = start_recorder(out)
        wait_recording(proc)
        wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)), what="recorder")
        stop, sent = threading.Event(), []
        thread = threading.Thread(target=_publish_at, args=(pub, 200, stop, sent))
        thread.start()
        time.sleep(rng.uniform(0.2, 1.8))  # before the first flush of the file and after it
        killed_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        time.sleep(0.05)
        stop.set()
        thread.join()
        while list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)):
            time.sleep(0.05)  # the next trial waits for its own recorder's token
        fixed = tmp_path / f"t{trial}.fixed.mcap"
        r = subprocess.run([TOOL, "record", "--recover", str(out), str(fixed)], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        _, msgs, meta = read_all(fixed)
        assert meta["hexwire"]["robot"] == "hex1"
        walks = [m for m in msgs if m[0] == "hex/hex1/cmd/walk"]
        seqs = [m[3] for m in walks]
        assert seqs == list(range(len(seqs))), f"trial {trial}: gaps in {seqs}"
        lost_s = (killed_ns - walks[-1][4]["stamp_ns"]) / 1e9 if walks else float("inf")
        sent_before = sum(1 for t in sent if t < killed_ns)
        figures.append((lost_s, len(seqs), sent_before, json.loads(r.stdout)["from_journal"]))
        assert lost_s <= 0.1, f"trial {trial}: the last message kept was sent {lost_s:.3f} s before the kill"
        check = subprocess.run([RERUN, "mcap", "check", str(fixed)], capture_output=True, text=True, env=RERUN_ENV)
        assert check.returncode == 0, check.stdout + check.stderr
    for i, (lost_s, kept, sent_before, journal) in enumerate(figures):
        print(f"trial {i}: kept {kept} of {sent_before} sent before the kill ({journal} from the journal), "
              f"last kept sent {lost_s * 1000:.1f} ms before it")


def _snapshot(path, to):
    """What a kill -9 leaves: the bytes the OS has (the recorder's own buffers are gone)."""
    to.write_bytes(path.read_bytes())
    return to


def test_recover_takes_the_chunks_then_what_only_the_journal_has(tmp_path):
    from hexwire.record import journal

    lines = []
    rec = record.Recorder(str(tmp_path / "a.mcap"), {"robot": "hex1"}, say=lines.append)
    key = "hex/hex1/cmd/walk"
    t0 = 1_000_000_000_000
    for i in range(300):                       # 5 ms apart: the chunk is closed once, at 1 s, after i = 200
        t = t0 + i * 5_000_000
        rec.write(key, json.dumps(walk(i, t)).encode(), t)
        if i == 200:
            before_reset = _snapshot(tmp_path / "a.mcap.journal", tmp_path / "old.journal")
        rec.tick(t)
    rec.write(key, b"[" * 100, t0 + 1_500_000_000)  # a refused payload travels through the journal too
    mcap_copy = _snapshot(tmp_path / "a.mcap", tmp_path / "k.mcap")
    _snapshot(tmp_path / "a.mcap.journal", tmp_path / "k.mcap.journal")

    result = recover(str(mcap_copy), str(tmp_path / "fixed.mcap"))
    assert (result.messages, result.from_journal, result.missing) == (301, 100, 0)
    assert result.journal.endswith("k.mcap.journal: end of file")
    _, msgs, meta = read_all_json(tmp_path / "fixed.mcap")
    assert [m[3] for m in msgs if m[0] == key] == list(range(300))
    assert meta["hexwire_refused"] == {f"{key} too_deep": "1"}
    assert lines and "too_deep" in lines[0]

    # killed between closing the chunk and emptying the journal: what both hold is taken once
    result = recover(str(mcap_copy), str(tmp_path / "dup.mcap"), str(before_reset))
    assert (result.messages, result.from_journal) == (201, 0)
    # a torn last entry (killed inside the write): everything before it
    (tmp_path / "k.mcap.journal").write_bytes((tmp_path / "k.mcap.journal").read_bytes()[:-7])
    result = recover(str(mcap_copy), str(tmp_path / "torn.mcap"))
    assert (result.messages, result.from_journal) == (300, 99) and "a torn entry at byte" in result.journal
    # the chunks lost (e.g. a power cut before the data reached the disk): the gap is reported
    cut = _snapshot(mcap_copy, tmp_path / "cut.mcap")
    cut.write_bytes(cut.read_bytes()[:200])
    result = recover(str(cut), str(tmp_path / "gap.mcap"), str(tmp_path / "k.mcap.journal"))
    assert (result.messages, result.missing) == (99, 201)  # the journal is the torn one
    # a file that is no journal is named as such
    (tmp_path / "x.journal").write_bytes(b"hello")
    assert "not a hexwire journal" in recover(str(mcap_copy), str(tmp_path / "x.mcap"), str(tmp_path / "x.journal")).journal
    rec.close()
    assert not (tmp_path / "a.mcap.journal").exists()
    assert journal.read(str(before_reset))[1] == "end of file"


def read_all_json(path):
    """read_all, for a file with raw channels too (their payloads are not JSON)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [(c.topic, m.log_time, m.publish_time, m.sequence, json.loads(m.data))
                for _, c, m in reader.iter_messages() if c.message_encoding == "json"]
        meta = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
    return summary, msgs, meta


def test_a_batch_is_in_the_journal_before_the_chunk_has_it(tmp_path, monkeypatch):
    """Recorder.write_batch writes the batch's journal entries (one write) before the messages go to
    the MCAP chunk: a recorder dying in the middle of a batch (here: its MCAP write raising at the
    40th message, the files then as a kill -9 leaves them) loses none of it; and a batch that runs
    past --rotate-s goes to two files, each message in the journal of its own file."""
    key = "hex/hex1/cmd/walk"
    t0 = 1_000_000_000_000
    rec = record.Recorder(str(tmp_path / "a.mcap"), {"robot": "hex1"})
    rec.write_batch([(key, json.dumps(walk(i, t0 + i)).encode(), t0 + i) for i in range(100)])
    real_write, written = McapLog.write, []

    class Killed(BaseException):
        pass

    def dies_at_the_40th(self, k, data, t):
        if len(written) == 40:
            raise Killed()
        written.append(t)
        return real_write(self, k, data, t)

    monkeypatch.setattr(McapLog, "write", dies_at_the_40th)
    with pytest.raises(Killed):
        rec.write_batch([(key, json.dumps(walk(i, t0 + i)).encode(), t0 + i) for i in range(100, 200)])
    monkeypatch.setattr(McapLog, "write", real_write)
    assert len(written) == 40
    mcap_copy = _snapshot(tmp_path / "a.mcap", tmp_path / "k.mcap")
    _snapshot(tmp_path / "a.mcap.journal", tmp_path / "k.mcap.journal")
    result = recover(str(mcap_copy), str(tmp_path / "fixed.mcap"))
    assert (result.messages, result.from_journal, result.missing) == (200, 200, 0)
    _, msgs, _ = read_all(tmp_path / "fixed.mcap")
    assert [m[3] for m in msgs] == list(range(200))

    rec = record.Recorder(str(tmp_path / "r.mcap"), {"robot": "hex1"}, rotate_ns=1_000_000)
    rec.write_batch([(key, json.dumps(walk(i, t0 + i)).encode(), t0 + i * 10_000) for i in range(150)])  # 1.5 ms
    first, second = [Path(f) for f in rec.summary()["files"]]
    assert (first.name, second.name) == ("r.mcap", "r.001.mcap")
    assert [m[3] for m in read_all(first)[1]] == list(range(100))  # its age ran out at 1 ms: finished
    fixed = _snapshot(second, tmp_path / "k2.mcap")
    _snapshot(Path(f"{second}.journal"), Path(f"{fixed}.journal"))
    result = recover(str(fixed), str(tmp_path / "fixed2.mcap"))
    assert (result.messages, result.from_journal, result.missing) == (50, 50, 0)
    assert [m[3] for m in read_all(tmp_path / "fixed2.mcap")[1]] == list(range(100, 150))
    rec.close()


def test_kill_9_under_a_flood_loses_at_most_a_second(tmp_path, session):
    """3 trials: `hexwire record` taking 3000 msg/s (its journal written a batch at a time), kill -9
    at a seeded random moment, --recover: no message missing before the last one kept, which was
    sent at most a second before the kill (the figures printed are far below it)."""
    import random
    import threading

    rng = random.Random(7)
    pub = session.declare_publisher(schemas.key("cmd_walk", "hex1"), congestion_control=zenoh.CongestionControl.BLOCK)
    figures = []
    for trial in range(3):
        out = tmp_path / f"f{trial}.mcap"
        proc = start_recorder(out)
        wait_recording(proc)
        wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)), what="recorder")
        wait_for(lambda: pub.matching_status.matching, what="the recorder's subscriber matched")
        stop, sent = threading.Event(), []
        thread = threading.Thread(target=_publish_at, args=(pub, 3000, stop, sent))
        thread.start()
        time.sleep(rng.uniform(0.5, 1.8))
        killed_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        stop.set()
        thread.join()
        while list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)):
            time.sleep(0.05)
        r = subprocess.run([TOOL, "record", "--recover", str(out), str(tmp_path / f"f{trial}.fixed.mcap")],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        walks = [m for m in read_all(tmp_path / f"f{trial}.fixed.mcap")[1] if m[0] == "hex/hex1/cmd/walk"]
        seqs = [m[3] for m in walks]
        assert seqs and seqs == list(range(len(seqs))), f"trial {trial}: gaps in what was recovered"
        lost_s = (killed_ns - walks[-1][4]["stamp_ns"]) / 1e9
        figures.append((lost_s, len(seqs), sum(1 for t in sent if t < killed_ns), json.loads(r.stdout)["from_journal"]))
        assert lost_s <= 1.0, f"trial {trial}: the last message kept was sent {lost_s:.3f} s before the kill"
    for i, (lost_s, kept, sent_before, journal) in enumerate(figures):
        print(f"trial {i}: kept {kept} of {sent_before} sent before the kill ({journal} from the journal), "
              f"last kept sent {lost_s * 1000:.1f} ms before it")
