"""The recorder's disk budget (`hexwire record --budget-mb`, record/budget.py): which closed files go
(pure: names, sizes and times in), what the folder scan counts as the recorder's own, the flags it
refuses, and a recorder process with a tiny budget and rotation that keeps its folder within it."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from hexwire import cli, schemas
from hexwire.record.budget import MB, budget_bytes, enforce, over_budget
from hexwire.record.ownfiles import OwnFile, finished, is_own_name, scan
from hexwire.record.recorder import Recorder
from hexwire.record.recording import load
from hexwire.zsession import open_session

from zenoh_helpers import use_private_hub, wait_for

TOOL = str(Path(sys.executable).parent / "hexwire")


def own(n: int, size: int, mtime: int, journal: bool = False) -> OwnFile:
    return OwnFile(f"hexwire-20260101-0000{n:02d}-000.mcap", size, mtime, journal)


def test_the_oldest_closed_files_go_until_the_rest_fit():
    a, b, c, d = own(1, 40, 10), own(2, 40, 20), own(3, 40, 30), own(4, 40, 40)
    assert over_budget([a, b, c, d], 160) == []            # exactly the budget: nothing
    assert over_budget([d, c, b, a], 159) == [a]           # oldest by time, whatever the order given
    assert over_budget([a, b, c, d], 80) == [a, b]
    assert over_budget([a, b, c, d], 0) == [a, b, c, d]
    # the open file is never deleted and counts for nothing, however large or old
    huge_open = own(0, 10**9, 1)
    assert over_budget([huge_open, b, c], 80, keep={huge_open.name}) == []
    assert over_budget([huge_open, b, c], 40, keep={huge_open.name}) == [b]
    # same time: by name; a recording's journal counts in its size
    e, f = own(5, 50, 99), own(6, 50, 99, journal=True)
    assert over_budget([f, e], 50) == [e]


@pytest.mark.parametrize("mb,rotate_mb,rotate_s,dir_mode,why", [
    (0, 1, None, True, "--budget-mb 0: a number of MB above 0"),
    (-5, 1, None, True, "--budget-mb -5: a number of MB above 0"),
    (float("nan"), 1, None, True, "--budget-mb nan: a number of MB above 0"),
    (float("inf"), 1, None, True, "--budget-mb inf: a number of MB above 0"),
    (10, None, None, True, "--budget-mb needs --rotate-mb or --rotate-s"),
    (10, 1, None, False, "--budget-mb needs --out DIR/"),
    (5, 10, None, True, "--budget-mb 5 is less than --rotate-mb 10"),
])
def test_bad_budgets_are_refused_saying_why(mb, rotate_mb, rotate_s, dir_mode, why):
    with pytest.raises(ValueError) as err:
        budget_bytes(mb, rotate_mb, rotate_s, dir_mode)
    assert str(err.value).startswith(why), str(err.value)


def test_a_good_budget_in_bytes():
    assert budget_bytes(2.5, 1, None, True) == 2_500_000 and budget_bytes(1, None, 60, True) == MB


@pytest.mark.parametrize("argv,why", [
    (["--budget-mb", "0", "--rotate-s", "1"], "--budget-mb 0: a number of MB above 0"),
    (["--budget-mb", "10"], "--budget-mb needs --rotate-mb or --rotate-s"),
    (["--budget-mb", "1", "--rotate-mb", "2"], "--budget-mb 1 is less than --rotate-mb 2"),
    (["--rotate-mb", "-1"], "--rotate-mb -1: a number above 0"),
    (["--gap-s", "nan"], "--gap-s nan: seconds, 0 or more"),
])
def test_the_command_refuses_bad_flags_before_it_records(argv, why, tmp_path, capsys):
    assert cli.main(["record", "--out", f"{tmp_path}/rec/", *argv]) == 2
    assert f"hexwire record: {why}" in capsys.readouterr().err
    assert not (tmp_path / "rec").exists()
    assert cli.main(["record", "--out", str(tmp_path / "one.mcap"), "--budget-mb", "5", "--rotate-s", "1"]) == 2
    assert "--budget-mb needs --out DIR/" in capsys.readouterr().err
    assert cli.main(["record", "--out", str(tmp_path / "one.mcap"), "--serve"]) == 2
    assert "--serve needs --out DIR/" in capsys.readouterr().err


def test_the_scan_counts_only_the_recorders_own_regular_files(tmp_path):
    names = ["hexwire-20260101-000001-000.mcap", "hexwire-20260101-000002-001.mcap",
             "hexwire-20260101-000002-001.mcap.journal", "hexwire-20260101-000003-1000.mcap"]
    for n in names:
        (tmp_path / n).write_bytes(b"x" * 10)
    for other in ("notes.txt", "keep.mcap", "hexwire-2026-000001-000.mcap", "hexwire-20260101-000009-000.mcap.part"):
        (tmp_path / other).write_bytes(b"y" * 1000)
    (tmp_path / "hexwire-20260101-000004-000.mcap").mkdir()
    (tmp_path / "hexwire-20260101-000005-000.mcap").symlink_to(tmp_path / "notes.txt")
    found = {f.name: (f.size, f.journal) for f in scan(tmp_path)}
    assert found == {names[0]: (10, False), names[1]: (20, True), names[3]: (10, False)}
    assert not is_own_name("../hexwire-20260101-000001-000.mcap") and not is_own_name("hexwire-20260101-000001-000.mcap/")


def test_enforce_deletes_a_recording_with_its_journal_and_says_so(tmp_path):
    old, new = "hexwire-20260101-000001-000.mcap", "hexwire-20260101-000002-000.mcap"
    (tmp_path / old).write_bytes(b"a" * 600)
    (tmp_path / f"{old}.journal").write_bytes(b"j" * 100)
    (tmp_path / new).write_bytes(b"b" * 600)
    (tmp_path / "mine.mcap").write_bytes(b"c" * 5000)
    for path in (tmp_path / old, tmp_path / f"{old}.journal"):  # a crash's leftover, long ago
        os.utime(path, ns=(10**18, 10**18))
    said = []
    assert enforce(tmp_path, 1000, None, said.append) == [old]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hexwire-20260101-000002-000.mcap", "mine.mcap"]
    assert len(said) == 1 and f"budget: deleted {old} (700 bytes" in said[0] and "over --budget-mb 0.001" in said[0]
    assert enforce(tmp_path, 100, tmp_path / new, said.append) == []  # the open one stays, whatever the budget
    # a recording with a journal written just now is another recorder's open file: it stays too
    other = "hexwire-20260101-000003-000.mcap"
    (tmp_path / other).write_bytes(b"o" * 600)
    (tmp_path / f"{other}.journal").write_bytes(b"j")
    for path in (tmp_path / other, tmp_path / new):
        os.utime(path, ns=(10**18, 10**18))  # both older than anything by their time
    assert enforce(tmp_path, 100, None, said.append) == [new] and (tmp_path / other).exists()


def test_the_recorder_names_its_files_as_the_budget_and_the_server_expect(tmp_path):
    rec = Recorder(f"{tmp_path}/", {"robot": "hex1"}, rotate_ns=1)
    for i in range(3):
        rec.write("hex/hex1/cmd/walk", b'{"seq": 1, "stamp_ns": 2}', 10**18 + i)
    assert all(is_own_name(p.name) for p in rec.files) and len(rec.files) == 3
    assert not finished(rec.files[-1])  # being written
    rec.close()
    assert all(finished(p) for p in rec.files)


def _publish(session, stop, sent):
    """sensor/ranges-sized messages of random text (zstd cannot shrink them) at about 600 kB/s."""
    pub = session.declare_publisher(schemas.key("motor_debug", "hex1"), congestion_control=zenoh.CongestionControl.BLOCK)
    i = 0
    while not stop.is_set():
        pub.put(json.dumps({"stamp_ns": time.time_ns(), "seq": i, "text": os.urandom(1500).hex()}))
        sent.append(i)
        i += 1
        time.sleep(0.005)


def test_a_recorder_with_a_tiny_budget_keeps_its_folder_within_it(tmp_path, monkeypatch):
    use_private_hub(monkeypatch)
    session = open_session()
    out = tmp_path / "rec"
    out.mkdir()
    (out / "keep-me.mcap").write_bytes(b"k" * 2_000_000)  # not the recorder's: never counted, never deleted
    (out / "notes.txt").write_text("mine")
    budget = 800_000
    proc = subprocess.Popen([TOOL, "record", "--out", f"{out}/", "--rotate-mb", "0.2", "--budget-mb", "0.8"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stop, sent, worst = threading.Event(), [], []
    try:
        wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/recorder/*", timeout=0.5)), what="recorder")
        thread = threading.Thread(target=_publish, args=(session, stop, sent))
        thread.start()
        deadline = time.monotonic() + 8
        while time.monotonic() < deadline:  # the closed files (those without a journal) at every moment
            closed = [f for f in scan(out) if not f.journal]
            worst.append(sum(f.size for f in closed))
            time.sleep(0.05)
        stop.set()
        thread.join()
        time.sleep(0.5)
    finally:
        stop.set()
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=20)
        session.close()
    assert proc.returncode == 0 and "Traceback" not in stderr, stderr
    summary = json.loads(stdout.strip().splitlines()[-1])
    deleted = [line for line in stderr.splitlines() if "budget: deleted" in line]
    print(f"{len(summary['files'])} files written, {len(deleted)} deleted, closed files at most {max(worst)} bytes "
          f"(budget {budget}), {sum(f.size for f in scan(out))} bytes left")
    assert len(summary["files"]) >= 6 and len(deleted) >= 3, (summary["files"], stderr)
    left = scan(out)
    assert sum(f.size for f in left) <= budget and not any(f.journal for f in left), left
    assert (out / "keep-me.mcap").stat().st_size == 2_000_000 and (out / "notes.txt").read_text() == "mine"
    # a file just closed may stand beside the others until the loop's next turn deletes the oldest
    assert max(worst) <= budget + 400_000, max(worst)
    # what is left are the newest files, whole, and the last message sent is in the last of them
    assert [f.name for f in left] == [Path(p).name for p in summary["files"]][-len(left):]
    seqs = [json.loads(r.data)["seq"] for f in left for r in load(str(out / f.name)).records]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))) and seqs[-1] == sent[-1], (seqs[:3], seqs[-3:], sent[-1])


def test_the_pi_units_recorder_command_line_is_one_the_recorder_takes():
    """deploy/hexwire-recorder.service: `hexwire record` with its recorder certificate's config, a
    folder of its own, rotation and a budget the recorder accepts, serving its files."""
    import argparse
    import configparser
    import shlex

    from hexwire.record import cli as record_cli

    repo = Path(__file__).resolve().parents[1]
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.read(repo / "deploy" / "hexwire-recorder.service")
    argv = shlex.split(unit["Service"]["ExecStart"])
    assert argv[0] == "/opt/hexwire/.venv/bin/hexwire" and argv[1] == "record"
    parser = argparse.ArgumentParser()
    record_cli.register(parser.add_subparsers())
    args = parser.parse_args(argv[1:])
    assert args.zenoh_config == "/etc/hexwire/recorder.json5" and args.serve and args.out.endswith("/")
    assert args.out.startswith("/var/lib/hexwire/") and unit["Service"]["StateDirectory"] == "hexwire"
    assert record_cli.source_options(args) == args.budget_mb * MB > 10 * args.rotate_mb * MB
    assert unit["Service"]["Restart"] == "always" and unit["Service"]["KillSignal"] == "SIGTERM"
    assert unit["Service"]["User"] == "hexwire" and "SupplementaryGroups" not in unit["Service"]  # no SPI, no GPIO
    assert "hexwire-edge.service" in unit["Unit"]["After"]
    readme = (repo / "deploy" / "README.md").read_text()
    assert "--role recorder --connect tls/localhost:7447" in readme and "hexwire-recorder.service" in readme
