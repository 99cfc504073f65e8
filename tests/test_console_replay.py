"""The console's Replay view (issue 15): GET /api/recordings lists the --recordings folder, GET
/api/replay?file=NAME returns one recording as a bounded timeline with the brain's outputs
recomputed by the replay core beside the recorded ones and every divergence; traversal, absolute
paths, non-MCAP and truncated files are refused with a clear error and the console keeps serving.
In chromium: the golden corridor played at 10x, scrubbed, the pose moving, "0 divergences"; a copy
with one brain/regulation tampered shows its divergence marked."""

from __future__ import annotations

import json
import shutil
import time
import urllib.parse
from pathlib import Path

import pytest

from hexwire import schemas
from hexwire.brain import replay
from hexwire.record.mcap_log import McapLog
from hexwire.record.recording import load

from console_helpers import Robotside, ServedConsole
from test_console_browser import CHROMIUM, Browser
from zenoh_helpers import use_private_hub, wait_for

ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = ROOT / "recordings" / "corridor.mcap"


def tampered_copy(path: Path) -> None:
    """corridor.mcap with the 100th recorded brain/regulation's heading PID output changed."""
    golden = load(str(CORRIDOR))
    seen = 0
    with open(path, "wb") as f:
        log = McapLog(f, golden.metadata["hexwire"])
        for r in sorted(golden.records + golden.refused, key=lambda r: r.log_time_ns):
            data = r.data
            if r.name == "brain_regulation" and r.message is not None:
                seen += 1
                if seen == 100:
                    msg = json.loads(data)
                    msg["heading_terms"]["out"] = round(msg["heading_terms"]["out"] + 0.05, 6)
                    data = schemas.canonical_json(msg)
            log.write(r.key, data, r.log_time_ns)
        log.finish()


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recordings")
    shutil.copy(CORRIDOR, folder / "corridor.mcap")
    tampered_copy(folder / "tampered.mcap")
    (folder / "notes.mcap").write_text("hello, not an MCAP file")
    data = CORRIDOR.read_bytes()
    (folder / "truncated.mcap").write_bytes(data[: len(data) // 2])
    (folder / "readme.txt").write_text("not listed")
    (folder / "live").mkdir()   # hexwire run's recordings/live/
    shutil.copy(CORRIDOR, folder / "live" / "hexwire-20260101-000000-000.mcap")
    (folder / "live" / "hexwire-20260101-000100-000.mcap").write_bytes(data[: len(data) // 3])  # a run still recording
    with pytest.MonkeyPatch.context() as mp:
        use_private_hub(mp)
        robot = Robotside(edge_token=True)
        s = ServedConsole(recordings=str(folder))
        s.robotside = robot
        yield s
        s.close()
        robot.close()


def get_json(served, path):
    status, ctype, body = served.get(path)
    assert ctype == "application/json", (status, ctype, body[:200])
    return status, json.loads(body)


def test_the_folder_s_recordings_are_listed(served):
    status, answer = get_json(served, "/api/recordings")
    assert status == 200
    by = {f["name"]: f for f in answer["recordings"]}
    assert set(by) == {"corridor.mcap", "tampered.mcap", "notes.mcap", "truncated.mcap",
                       "live/hexwire-20260101-000000-000.mcap", "live/hexwire-20260101-000100-000.mcap"}
    assert [f["name"] for f in answer["recordings"]][-2:] == ["live/hexwire-20260101-000100-000.mcap",
                                                               "live/hexwire-20260101-000000-000.mcap"]  # newest first
    assert by["live/hexwire-20260101-000000-000.mcap"]["maze"] == "corridor"
    assert "not a readable MCAP file" in by["live/hexwire-20260101-000100-000.mcap"]["error"]
    c = by["corridor.mcap"]
    assert c["size"] == CORRIDOR.stat().st_size and c["robot"] == "hex1" and c["maze"] == "corridor"
    golden = load(str(CORRIDOR))
    assert abs(c["duration_s"] - (golden.records[-1].log_time_ns - golden.records[0].log_time_ns) / 1e9) < 0.1
    assert "error" in by["notes.mcap"] and "error" in by["truncated.mcap"]


def test_a_golden_loads_bounded_with_zero_divergences_and_is_cached(served):
    t0 = time.monotonic()
    status, doc = get_json(served, "/api/replay?file=corridor.mcap")
    first = time.monotonic() - t0
    assert status == 200, doc
    assert doc["robot"] == "hex1" and doc["maze_name"] == "corridor" and doc["maze"]["segments"]
    outputs = sum(1 for r in load(str(CORRIDOR)).records if replay.is_brain_output(r))
    assert doc["divergence_count"] == 0 and doc["divergences"] == [] and doc["compared"] == outputs > 400
    for kind in ("sensor_ranges", "sim_truth", "brain_regulation", "brain_decision", "cmd_walk"):
        assert 0 < len(doc["series"][kind]) <= doc["max_samples"], kind
    for kind in ("brain_regulation", "brain_decision", "cmd_walk"):
        assert len(doc["recomputed"][kind]) == doc["counts"]["recorded"][kind] > 0
    assert doc["series"]["brain_regulation"] == doc["recomputed"]["brain_regulation"]
    times = [t for t, _ in doc["series"]["sim_truth"]]
    assert times == sorted(times) and times[-1] <= doc["duration_s"]
    t0 = time.monotonic()
    status, again = get_json(served, "/api/replay?file=corridor.mcap")
    assert again == doc and time.monotonic() - t0 < first  # deterministic, and from the cache


def test_a_live_recording_replays_like_any_other(served):
    status, doc = get_json(served, "/api/replay?file=" + urllib.parse.quote("live/hexwire-20260101-000000-000.mcap"))
    assert status == 200, doc
    assert doc["file"] == "live/hexwire-20260101-000000-000.mcap" and doc["divergence_count"] == 0 and doc["compared"] > 400


def test_a_tampered_output_is_a_divergence_with_both_values(served):
    status, doc = get_json(served, "/api/replay?file=tampered.mcap")
    assert status == 200, doc
    assert doc["divergence_count"] == 1
    (d,) = doc["divergences"]
    assert d["output"] == "brain_regulation" and d["index"] == 99 and 0 < d["t"] < doc["duration_s"]
    assert abs(d["recorded"]["heading_terms"]["out"] - d["recomputed"]["heading_terms"]["out"] - 0.05) < 1e-6


@pytest.mark.parametrize("name, status, says", [
    ("../x.mcap", 400, "no other folder, no '..'"),
    ("/etc/passwd", 400, "no other folder"),
    ("%2Fetc%2Fpasswd", 400, "no other folder"),
    ("..%2F..%2Frecordings%2Fcorridor.mcap", 400, "no other folder"),
    ("live/..%2Fcorridor.mcap", 400, "no other folder"),
    ("live/sub%2Fx.mcap", 400, "no other folder"),
    ("live/missing.mcap", 404, "no such recording"),
    ("readme.txt", 400, "not an MCAP recording"),
    ("missing.mcap", 404, "no such recording"),
    ("notes.mcap", 422, "not a readable MCAP file"),
    ("truncated.mcap", 422, "cut short"),
])
def test_a_bad_file_is_refused_with_a_clear_error_and_the_console_still_serves(served, name, status, says):
    got, answer = get_json(served, f"/api/replay?file={name}")
    assert got == status and says in answer["error"], answer
    assert "/" not in answer["error"].split(":")[0] or name.startswith(("/", "..", "%", "live/")), answer  # no path leaked
    assert get_json(served, "/api/recordings")[0] == 200
    assert served.state()["pump"]


@pytest.mark.parametrize("query", ["", "?file=a.mcap&file=b.mcap", "?robot=hex1", "?file"])
def test_a_bad_query_is_refused(served, query):
    got, answer = get_json(served, f"/api/replay{query}")
    assert got == 400 and "error" in answer


def test_a_foreign_origin_cannot_read_a_recording(served):
    got, answer = get_json_headers(served, "/api/replay?file=corridor.mcap", {"Origin": "http://evil.example"})
    assert got == 403


def get_json_headers(served, path, headers):
    status, _, body = served.get(path, headers)
    return status, json.loads(body)


# ---- the page, in chromium ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def page(served, tmp_path_factory):
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: `make setup` installs the Debian package chromium")
    browser = Browser(tmp_path_factory.mktemp("chromium-profile"))
    browser.call("Page.navigate", session=True, url=served.url)
    wait_for(lambda: browser.js("document.readyState") == "complete" and browser.js("!!window.hexwireReplay"),
             what="the page")
    yield browser
    browser.close()


def choose(browser, name):
    browser.js(f"(() => {{ const s = document.getElementById('replay-file'); s.value = {json.dumps(name)}; "
               "s.dispatchEvent(new Event('change')); })()")


def test_replay_in_the_browser_plays_scrubs_and_marks_divergences(page, served, tmp_path_factory):
    out = Path(tmp_path_factory.getbasetemp())
    page.click("#btn-replay")
    wait_for(lambda: page.js("document.querySelectorAll('#replay-file option').length") >= 5, what="the recordings listed")
    assert "live commands" in page.js("document.getElementById('replay-note').textContent")
    choose(page, "corridor.mcap")
    wait_for(lambda: page.js("!!(window.hexwireReplay.doc && window.hexwireReplay.doc.file === 'corridor.mcap')"),
             timeout=30, what="corridor.mcap loaded")
    assert page.js("document.getElementById('replay-count').textContent") == "0 divergences"
    pose0 = page.js("window.hexwireReplay.pose")
    # a live key does nothing in Replay, and the page says why
    served.robotside.drain("cmd_walk")
    page.key("keyDown", "w")
    time.sleep(0.4)
    page.key("keyUp", "w")
    assert "Replay" in page.js("document.getElementById('drive-hint').textContent")
    time.sleep(0.3)
    assert served.robotside.drain("cmd_walk") == []  # nothing reached zenoh
    page.js("(() => { const s = document.getElementById('replay-speed'); s.value = '10'; s.dispatchEvent(new Event('change')); })()")
    page.click("#replay-play")
    time.sleep(1.5)
    clock = page.js("window.hexwireReplay.clock")
    assert 10 <= clock <= 20, clock  # 1.5 s at 10x
    pose1 = page.js("window.hexwireReplay.pose")
    assert pose1 != pose0 and abs(pose1[0] - pose0[0]) + abs(pose1[1] - pose0[1]) > 0.1, (pose0, pose1)
    page.screenshot(out / "replay-playing.png")
    page.click("#replay-play")  # pause
    page.js("(() => { const s = document.getElementById('replay-scrub'); s.value = '5'; s.dispatchEvent(new Event('input')); })()")
    assert abs(page.js("window.hexwireReplay.clock") - 5) < 0.01
    pose2 = page.js("window.hexwireReplay.pose")
    assert pose2 != pose1
    assert page.js("hexwireCharts.charts.ranges.cols[0].length") > 100
    time.sleep(0.3)
    page.screenshot(out / "replay-corridor.png")
    page.js("document.getElementById('charts-box').scrollIntoView()")
    time.sleep(0.3)
    page.screenshot(out / "replay-charts.png")
    page.js("window.scrollTo(0, 0)")

    choose(page, "tampered.mcap")
    wait_for(lambda: page.js("!!(window.hexwireReplay.doc && window.hexwireReplay.doc.file === 'tampered.mcap')"),
             timeout=30, what="tampered.mcap loaded")
    assert page.js("document.getElementById('replay-count').textContent") == "1 divergence"
    assert page.js("document.querySelectorAll('#replay-marks span:not(.clock)').length") == 1
    t = page.js("window.hexwireReplay.doc.divergences[0].t")
    page.js(f"(() => {{ const s = document.getElementById('replay-scrub'); s.value = '{t}'; s.dispatchEvent(new Event('input')); }})()")
    assert page.js("document.querySelectorAll('#replay-compare td.diff').length") >= 1
    assert "brain_regulation" in page.js("document.getElementById('replay-divergences').textContent")
    time.sleep(0.3)  # a redraw of the charts (every 100 ms)
    page.screenshot(out / "replay-divergence.png")

    choose(page, "truncated.mcap")
    wait_for(lambda: "cut short" in page.js("document.getElementById('replay-status').textContent"),
             what="the truncated file refused on the page")
    page.click("#btn-live")
    assert page.js("document.getElementById('replay-box').hidden")
