"""Replay of the golden recordings through the brain's pure core, as regression tests of corridor
regulation; a changed gain must show; broken files get a clear error and can be recovered."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hexwire import schemas
from hexwire.brain import params as brain_params
from hexwire.brain import replay
from hexwire.record.recording import Record, RecordingError, load

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = sorted((ROOT / "recordings").glob("*.mcap"))
TOOL = str(Path(sys.executable).parent / "hexwire")
RERUN = str(Path(sys.executable).parent / "rerun")


def hexwire(*args):
    return subprocess.run([TOOL, *args], capture_output=True, text=True)


def test_there_are_golden_recordings_covering_straights_turns_and_a_dead_end():
    assert {p.stem for p in GOLDEN} >= {"corridor", "l-turn", "training"}
    decisions = set()
    for path in GOLDEN:
        assert path.stat().st_size < 5_000_000, path
        decisions |= {r.message["decision"] for r in load(str(path)).records if r.name == "brain_decision"}
    assert {"go_forward", "turn_left", "turn_right", "turn_around"} <= decisions


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem)
def test_golden_recording_replays_identically(path, tmp_path):
    report = tmp_path / "report.json"
    r = hexwire("replay", str(path), "--check", "--report", str(report))
    assert r.returncode == 0, r.stdout + r.stderr
    rep = json.loads(report.read_text())
    assert rep["divergences"] == 0 and rep["outputs_compared"] > 100
    m = rep["metrics"]
    assert m["rms_lateral_offset_m"] < 0.05 and m["regulation_samples"] > 100
    assert set(m["pid_term_ranges"]) >= {"offset.p", "offset.i", "offset.d", "heading.p", "heading.i", "heading.d"}


def changed_gain_file(tmp_path) -> Path:
    p = brain_params.load()
    p["offset_pid"]["kp"] *= 1.5
    path = tmp_path / "params.json"
    path.write_text(json.dumps(p))
    return path


def test_a_changed_pid_gain_fails_the_check(tmp_path):
    r = hexwire("replay", str(ROOT / "recordings" / "corridor.mcap"), "--check", "--params", str(changed_gain_file(tmp_path)))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "outputs differ; first at t=" in r.stdout and "into the recording" in r.stdout
    assert "expected:" in r.stdout and "got:" in r.stdout


def test_bless_rewrites_outputs_and_keeps_inputs(tmp_path):
    copy = tmp_path / "corridor.mcap"
    shutil.copy(ROOT / "recordings" / "corridor.mcap", copy)
    gains = changed_gain_file(tmp_path)
    before = load(str(copy))
    r = hexwire("replay", str(copy), "--params", str(gains), "--bless")
    assert r.returncode == 0 and "blessed" in r.stdout, r.stdout + r.stderr
    after = load(str(copy))
    inputs = lambda rec: [(x.log_time_ns, x.key, x.data) for x in rec.records if not replay.is_brain_output(x)]
    assert inputs(after) == inputs(before)
    assert hexwire("replay", str(copy), "--check", "--params", str(gains)).returncode == 0
    assert hexwire("replay", str(copy), "--check").returncode == 1


def test_truncated_recording_gives_clear_error_then_recovers(tmp_path):
    data = (ROOT / "recordings" / "l-turn.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    r = hexwire("replay", str(cut), "--check")
    assert r.returncode == 2
    assert str(cut) in r.stderr and "--recover" in r.stderr
    with pytest.raises(RecordingError, match="never finished|cut short"):
        load(str(cut))
    fixed = tmp_path / "fixed.mcap"
    rec = hexwire("record", "--recover", str(cut), str(fixed))
    assert rec.returncode == 0, rec.stderr
    assert json.loads(rec.stdout)["recovered_messages"] > 100
    # the inputs that survived replay to exactly the outputs that survived, up to the cut
    recovered = load(str(fixed))
    result = replay.run(recovered)
    outputs = [r for r in recovered.records if replay.is_brain_output(r)]
    assert len(outputs) > 50
    extra = [d for d in result.divergences if d.expected is not None]
    assert extra == [], extra[:1]


def test_not_an_mcap_file_is_refused(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("hello")
    r = hexwire("replay", str(bad))
    assert r.returncode == 2 and "not a readable MCAP file" in r.stderr
    assert hexwire("replay", str(tmp_path / "missing.mcap")).returncode == 2


def test_check_fails_on_a_recording_with_nothing_to_compare(tmp_path):
    """A file without the brain's traffic (here only the simulator's truth) is no passed check."""
    from hexwire.record.mcap_log import McapLog

    golden = load(str(ROOT / "recordings" / "corridor.mcap"))
    path = tmp_path / "truth-only.mcap"
    with open(path, "wb") as f:
        log = McapLog(f, golden.metadata["hexwire"])
        for r in golden.records:
            if r.name == "sim_truth":
                log.write(r.key, r.data, r.log_time_ns)
        log.finish()
    r = hexwire("replay", str(path), "--check")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "nothing to compare: no brain inputs" in r.stderr and "--check fails" in r.stderr
    assert "identical" not in r.stdout
    plain = hexwire("replay", str(path))  # without --check: said, not failed
    assert plain.returncode == 0 and "nothing to compare" in plain.stderr


def test_replay_is_deterministic():
    rec = load(str(ROOT / "recordings" / "corridor.mcap"))
    a, b = replay.run(rec), replay.run(rec)
    canon = lambda res: [schemas.canonical_json(m) for _, _, m in res.produced]
    assert canon(a) == canon(b)


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem)
def test_another_mcap_reader_opens_the_recording(path):
    """rerun's MCAP reader (rerun-sdk ships `rerun mcap check`), with every channel and schema intact."""
    r = subprocess.run([RERUN, "mcap", "check", str(path)], capture_output=True, text=True,
                       env={"RERUN_ANALYTICS": "false", "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stdout + r.stderr
    recording = load(str(path))
    topics = {line.split()[3] for line in r.stdout.splitlines() if line.startswith("ok ")}
    assert topics == set(recording.channels) | {"/foxglove/hex1/scene", "/foxglove/hex1/tf", "/foxglove/hex1/rays"}
    assert all(enc == "json" and schema and schema.startswith("hexwire.") for enc, schema in recording.channels.values())
    info = subprocess.run([RERUN, "mcap", "info", str(path)], capture_output=True, text=True,
                          env={"RERUN_ANALYTICS": "false", "PATH": "/usr/bin:/bin"})
    assert info.returncode == 0, info.stderr
    for schema in {s for _, s in recording.channels.values()}:
        assert schema in info.stdout


def test_refused_payloads_in_a_recording_are_skipped_by_replay_and_view_and_kept_by_bless(tmp_path):
    from hexwire.record.mcap_log import McapLog
    from hexwire.ops.view.cli import convert

    golden = load(str(ROOT / "recordings" / "corridor.mcap"))
    path = tmp_path / "with-refused.mcap"
    bad = {1: ("hex/hex1/sensor/ranges", b"[" * 2000), 500: ("hex/hex1/cmd/walk", b"\xff\xfe"),
           900: ("hex/hex1/mode", b"7")}
    with open(path, "wb") as f:
        log = McapLog(f, golden.metadata["hexwire"])
        for i, r in enumerate(golden.records):
            if i in bad:
                log.write(bad[i][0], bad[i][1], r.log_time_ns)
            log.write(r.key, r.data, r.log_time_ns)
        log.finish({"hexwire_dropped": {"messages": 3}})
    rec = load(str(path))
    assert [(r.key, r.refused) for r in rec.refused] == [("hex/hex1/sensor/ranges", "too_deep"),
                                                         ("hex/hex1/cmd/walk", "not_utf8"), ("hex/hex1/mode", "not_object")]
    assert len(rec.records) == len(golden.records)
    r = hexwire("replay", str(path), "--check")  # the raw payloads never reach the brain's core
    assert r.returncode == 0, r.stdout + r.stderr
    summary = convert(rec, str(tmp_path / "v.rrd"), None)
    assert summary["messages_shown"] == convert(golden, str(tmp_path / "g.rrd"), None)["messages_shown"]
    assert hexwire("replay", str(path), "--bless").returncode == 0
    blessed = load(str(path))
    assert [(r.log_time_ns, r.key, r.refused, r.data) for r in blessed.refused] == \
        [(r.log_time_ns, r.key, r.refused, r.data) for r in rec.refused]
    assert blessed.metadata == rec.metadata  # the counts of what was refused and dropped too


def test_several_files_replay_in_parallel_reported_in_the_order_given():
    files = [str(ROOT / "recordings" / n) for n in ("l-turn.mcap", "corridor.mcap")]
    both = hexwire("replay", *files, "--check")
    assert both.returncode == 0, both.stdout + both.stderr
    assert both.stdout == "".join(hexwire("replay", f, "--check").stdout for f in files)
    missing = hexwire("replay", files[1], str(ROOT / "recordings" / "no-such.mcap"), "--check", "--json")
    assert missing.returncode == 2 and "no-such.mcap" in missing.stderr
    reports = json.loads(missing.stdout)
    assert [r and r["file"] for r in reports] == [files[1], None] and reports[0]["divergences"] == 0


def test_the_fast_comparison_finds_what_the_old_one_found(tmp_path):
    rec = load(str(ROOT / "recordings" / "corridor.mcap"))
    gains = json.loads(changed_gain_file(tmp_path).read_text())
    for params in (None, gains):
        new, old = replay.run(rec, params), replay.run_legacy(rec, params)
        assert (new.divergences, new.compared, new.inputs) == (old.divergences, old.compared, old.inputs)
        assert [schemas.canonical_json(m) for *_, m in new.produced] == [schemas.canonical_json(m) for *_, m in old.produced]
    assert new.divergences


def test_the_brains_obstacle_gait_is_an_output_compared_and_the_consoles_is_not():
    def record(name, **body):
        msg = {"stamp_ns": 1, "seq": 0, **body}
        return Record(1, schemas.key(name), name, "hex1", schemas.canonical_json(msg), msg)
    assert "cmd_obstacle_gait" in replay.OUTPUTS
    assert replay.is_brain_output(record("cmd_obstacle_gait", engaged=True, source="brain"))
    assert not replay.is_brain_output(record("cmd_obstacle_gait", engaged=True, source="console"))
    assert not replay.is_brain_output(record("cmd_walk", x=0, y=0, rotation=0, source="console"))
