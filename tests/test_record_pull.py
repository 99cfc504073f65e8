"""`hexwire record pull` and the recorder's `--serve` (record/pull.py, record/serve.py) over real zenoh:
a served folder on the loopback hub pulled by the command, byte for byte, a second pull fetching
nothing, a truncated copy completed, a pull cut short resumed, hostile and closed-off names refused;
and through the edge's router on loopback TLS, the recorder with its recorder certificate serving
an operator's pull while an observer gets nothing."""

import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from hexwire import schemas
from hexwire.keys.store import Deployment
from hexwire.record.pull import PART_SUFFIX, Puller, plan
from hexwire.record.recorder import Recorder
from hexwire.record.serve import CHUNK_MAX_BYTES, Folder, Refused, Server
from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared, open_session

from secure_helpers import Lines
from zenoh_helpers import free_port, use_private_hub, wait_for

TOOL = str(Path(sys.executable).parent / "hexwire")


def test_what_is_here_decides_what_is_fetched():
    assert plan(100, 100, None) == "check"       # kept if its sha256 is right
    assert plan(100, 40, None) == "complete"     # a truncated copy: continued
    assert plan(100, 140, None) == "fetch"
    assert plan(100, None, 60) == "resume"       # a pull cut short
    assert plan(100, None, 100) == "resume"
    assert plan(100, None, 160) == "fetch"
    assert plan(100, None, None) == "fetch"
    assert plan(100, 40, 70) == "complete"       # the copy under its own name wins over an old part


def make_folder(folder: Path) -> tuple[Recorder, list[Path]]:
    """Three closed recordings of real messages (one over a chunk's size), one being written, one a
    crash left (cut, with its journal), and files of others."""
    folder.mkdir()
    rec = Recorder(f"{folder}/", {"robot": "hex1"}, rotate_ns=10**9)
    t = 1_800_000_000 * 10**9
    for i in range(1200):  # three files, the second of more than one chunk (random text: zstd keeps half of it)
        second = 200 <= i < 1000
        body = {"stamp_ns": t, "seq": i, "text": os.urandom(1500 if second else 30).hex()}
        rec.write("hex/hex1/motor/debug", json.dumps(body).encode(), t + (0 if i < 200 else 10**9 if second else 2 * 10**9) + i)
    rec.write("hex/hex1/motor/debug", b'{"seq": 0, "stamp_ns": 0}', t + 4 * 10**9)  # a fourth file: open
    closed = rec.files[:3]
    crashed = folder / "hexwire-20260101-000000-000.mcap"
    crashed.write_bytes(closed[0].read_bytes()[:5000])
    (folder / f"{crashed.name}.journal").write_bytes(b"HXJOURNAL1\n")
    (folder / "secret.txt").write_text("not served")
    (folder / "hexwire-20260101-000001-000.mcap.part").write_bytes(b"not served either")
    return rec, closed


@pytest.fixture
def served(tmp_path, monkeypatch):
    use_private_hub(monkeypatch)
    rec, closed = make_folder(tmp_path / "robot")
    session = open_session()
    server = Server(session, "hex1", tmp_path / "robot", print)
    server.folder.open_name = rec.files[-1].name
    yield tmp_path, closed, rec.files[-1], session
    server.close()
    session.close()
    rec.close()


def pull(out: Path, *extra) -> tuple[int, dict, str]:
    r = subprocess.run([TOOL, "record", "pull", "--out", str(out), *extra], capture_output=True, text=True, timeout=60)
    summary = json.loads(r.stdout.strip().splitlines()[-1]) if r.stdout.strip() else {}
    return r.returncode, summary, r.stderr


def test_a_pull_brings_every_closed_file_whole_then_nothing_then_completes_what_was_cut(served):
    tmp_path, closed, open_file, _ = served
    out = tmp_path / "laptop"
    code, summary, err = pull(out)
    assert code == 0 and "Traceback" not in err, err
    assert summary["fetched"] == 3 and summary["failed"] == [] and summary["bytes"] == sum(p.stat().st_size for p in closed)
    assert summary["open_on_robot"] == open_file.name
    assert summary["unfinished_on_robot"] == ["hexwire-20260101-000000-000.mcap"]
    assert sorted(p.name for p in out.iterdir()) == [p.name for p in closed]  # no .part left, nothing else
    for p in closed:
        assert (out / p.name).read_bytes() == p.read_bytes()
    assert closed[1].stat().st_size > CHUNK_MAX_BYTES  # came in more than one chunk
    # again: everything is here, nothing is fetched
    code, summary, err = pull(out)
    assert code == 0 and summary["have"] == 3 and summary["fetched"] == summary["completed"] == 0 and summary["bytes"] == 0
    # a truncated copy is completed from where it ends; a copy with a wrong byte is fetched again
    size = closed[1].stat().st_size
    with open(out / closed[1].name, "r+b") as f:
        f.truncate(size // 3)
    bad = bytearray(closed[2].read_bytes())
    bad[100] ^= 0xFF
    (out / closed[2].name).write_bytes(bytes(bad))
    code, summary, err = pull(out)
    assert code == 0 and summary["completed"] == 1 and summary["fetched"] == 1 and summary["have"] == 1, (summary, err)
    assert summary["bytes"] == size - size // 3 + closed[2].stat().st_size
    assert "its sha256 is not the recorder's: fetched again" in err
    for p in closed:
        assert (out / p.name).read_bytes() == p.read_bytes()


def test_a_pull_cut_short_resumes_and_a_wrong_prefix_is_fetched_again(served):
    tmp_path, closed, _, session = served
    out = tmp_path / "laptop"
    out.mkdir()
    whole = closed[1].read_bytes()
    (out / (closed[1].name + PART_SUFFIX)).write_bytes(whole[:CHUNK_MAX_BYTES // 2])  # as a pull cut short leaves it
    (out / (closed[2].name + PART_SUFFIX)).write_bytes(b"x" * 100)                    # not the recorder's bytes
    said = []
    summary = Puller(session, "hex1", out, said.append).run()
    assert summary["resumed"] == 1 and summary["fetched"] == 2 and summary["failed"] == [], (summary, said)
    assert any("the first 100 bytes here are not the recorder's" in s for s in said), said
    for p in closed:
        assert (out / p.name).read_bytes() == p.read_bytes()
    assert not list(out.glob("*" + PART_SUFFIX))


def ask(session, name, offset="0", length=None) -> tuple[bytes | None, str | None]:
    params = {"name": name, "offset": offset, **({"length": length} if length is not None else {})}
    [reply] = list(session.get(zenoh.Selector(schemas.key("recordings_file", "hex1"), params), timeout=5))
    return (reply.ok.payload.to_bytes(), None) if reply.ok is not None else (None, reply.err.payload.to_string())


def test_hostile_and_closed_off_names_are_refused_and_chunks_are_bounded(served):
    tmp_path, closed, open_file, session = served
    up = os.pardir + "/"  # names that climb out of the served folder (spelled so: tests/test_layout.py)
    for name in (up + "robot/" + closed[0].name, "/etc/passwd", up * 2 + "etc/passwd", "secret.txt", closed[0].name + "/..",
                 "hexwire-20260101-000001-000.mcap.part", closed[0].name + ".journal"):
        data, err = ask(session, name)
        assert data is None and "not one of the recorder's files" in err, (name, err)
    data, err = ask(session, open_file.name)
    assert data is None and "not closed (being written" in err
    data, err = ask(session, "hexwire-20260101-000000-000.mcap")  # the crash's leftover, with its journal
    assert data is None and "not closed" in err
    data, err = ask(session, "hexwire-20991231-235959-000.mcap")
    assert data is None and "no such recording" in err
    for offset, length, why in (("-1", None, "offset '-1'"), ("x", None, "offset 'x'"), ("0", "0", "length 0"),
                                ("0", str(CHUNK_MAX_BYTES + 1), f"length {CHUNK_MAX_BYTES + 1}: from 1 to"),
                                (str(10**9), None, "beyond the end")):
        data, err = ask(session, closed[0].name, offset, length)
        assert data is None and why in err, (offset, length, err)
    data, err = ask(session, closed[1].name)
    assert err is None and data == closed[1].read_bytes()[:CHUNK_MAX_BYTES]
    data, err = ask(session, closed[0].name, "100", "50")
    assert data == closed[0].read_bytes()[100:150]
    [reply] = list(session.get(schemas.key("recordings_list", "hex1"), timeout=5))
    listing = schemas.validate("recordings_list", json.loads(reply.ok.payload.to_bytes()))
    assert [(f["name"], f["size"], f["sha256"]) for f in listing["files"]] == [
        (p.name, p.stat().st_size, hashlib.sha256(p.read_bytes()).hexdigest()) for p in closed]


def test_the_folder_view_serves_no_file_with_a_journal_or_unfinished(tmp_path):
    folder = Folder(tmp_path)
    name = "hexwire-20260101-000000-000.mcap"
    rec = Recorder(str(tmp_path / name), {"robot": "hex1"})
    rec.write("hex/hex1/motor/debug", b'{"seq": 0, "stamp_ns": 0}', 1)
    rec.tick(2 * 10**9)  # chunks on disk, journal still there: being written
    assert folder.listing(0)["files"] == [] and folder.listing(0)["unfinished"] == [name]
    with pytest.raises(Refused, match="not closed"):
        folder.chunk(name, "0", None)
    rec.close()
    assert [f["name"] for f in folder.listing(0)["files"]] == [name]
    assert folder.chunk(name, "0", None) == (tmp_path / name).read_bytes()


# the robot side of the secure test: the edge's zenoh config as a bare router publishing the ranges
ROUTER = r"""
import itertools, sys, time
from hexwire import schemas
from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared
session = open_prepared(prepare(sys.argv[1]))
print("up", flush=True)
for seq in itertools.count():
    session.put("hex/hex1/sensor/ranges", schemas.canonical_json({"stamp_ns": time.time_ns(), "seq": seq,
                "ir_down": 0.1, "ir_fl": 0.3, "ir_bl": 0.3, "ir_fr": 0.3, "ir_br": 0.3, "lidar": 2.0}))
    time.sleep(0.004)
"""


def test_through_the_edges_router_the_recorder_serves_an_operator_and_not_an_observer(tmp_path):
    d = Deployment(tmp_path / "keys")
    d.init("hex1", f"tls/127.0.0.1:{free_port()}")
    for name, role in (("pi-rec", "recorder"), ("op", "operator"), ("obs", "observer")):
        d.issue(name, role)
    robot = subprocess.Popen([sys.executable, "-c", ROUTER, str(d.dir / "robot.json5")], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    assert robot.stdout.readline().startswith("up"), robot.stderr.read()
    rec = subprocess.Popen([TOOL, "record", "--zenoh-config", str(d.dir / "pi-rec.json5"), "--out", f"{tmp_path}/pi/",
                            "--rotate-s", "1", "--budget-mb", "50", "--serve"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = Lines(rec.stderr)
    op = open_prepared(prepare(d.dir / "op.json5"))
    try:
        err.wait_for("hexwire record: hex/hex1/** -> ", proc=rec)
        # its token, through the access control; then two closed files of ranges
        wait_for(lambda: [r for r in op.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5) if r.ok],
                 what="the recorder's token")
        wait_for(lambda: len([p for p in (tmp_path / "pi").glob("*.mcap")]) >= 3, timeout=20, what="two files closed")
        code, summary, out = pull(tmp_path / "laptop", "--zenoh-config", str(d.dir / "op.json5"))
        assert code == 0 and summary["fetched"] >= 2 and summary["failed"] == [], out
        for name in [p.name for p in (tmp_path / "laptop").iterdir()]:
            assert (tmp_path / "laptop" / name).read_bytes() == (tmp_path / "pi" / name).read_bytes()
        code, summary, out = pull(tmp_path / "obs", "--zenoh-config", str(d.dir / "obs.json5"), "--timeout", "2")
        assert code == 1 and "no recorder answered on hex/hex1/recordings/list in 2 s" in out, out
        assert not (tmp_path / "obs").exists()
    finally:
        op.close()
        rec.send_signal(signal.SIGTERM)
        stdout, _ = rec.communicate(timeout=20)
        robot.terminate()
        robot.wait(10)
    assert rec.returncode == 0 and "Traceback" not in err.text(), err.text()
    result = json.loads(stdout.strip().splitlines()[-1])
    assert result["messages"] > 200 and result["dropped"] == 0
