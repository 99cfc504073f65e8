"""Golden guards: the golden recordings in recordings/ guard every part, not only the brain's code.
Each golden scenario is run again exactly as `make recordings` makes it and must give the committed
file byte for byte (drift in the simulator, the firmware, the edge or the brain shows as its first
differing message); brain/params.json must hold the gains the goldens were made with; the
recordings' log times start at the epoch of schemas/keys.json."""

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from golden_diff import first_difference, metadata, read

from hexwire import schemas
from hexwire.brain import params as brain_params
from hexwire.record.foxglove import is_foxglove_topic
from hexwire.sim.scenario.recorder import sim_log_time_epoch

ROOT = Path(__file__).resolve().parent.parent
TOOL = str(Path(sys.executable).parent / "hexwire")
MAZES = ("corridor", "l-turn", "training", "corridor-bar")  # the Makefile's GOLDEN_MAZES
BLESS = ("after an intended change: `make bless` (remakes recordings/*.mcap as `make recordings` does and "
         "replays each with --check), then review the figures and commit recordings/")


def golden(maze: str) -> Path:
    return ROOT / "recordings" / f"{maze}.mcap"


def command(maze: str, out: str) -> list[str]:
    """The Makefile's: `hexwire scenario mazes/<m>.maze --seed 0 --record recordings/<m>.mcap`."""
    return [TOOL, "scenario", f"mazes/{maze}.maze", "--seed", "0", "--record", out]


def test_the_makefile_makes_the_goldens_as_this_test_remakes_them():
    makefile = (ROOT / "Makefile").read_text()
    assert f"GOLDEN_MAZES := {' '.join(MAZES)}\n" in makefile
    assert "hexwire scenario mazes/$$m.maze --seed 0 --record recordings/$$m.mcap" in makefile
    assert {p.stem for p in (ROOT / "recordings").glob("*.mcap")} == set(MAZES)
    for maze in MAZES:  # and the files say they were made so
        meta = metadata(str(golden(maze)))["hexwire"]
        assert (meta["maze"], meta["seed"], meta["source"]) == (maze, "0", "hexwire scenario")
        assert "firmware" not in meta  # the host firmware


@pytest.fixture(scope="module")
def rerecorded(tmp_path_factory):
    """Every golden scenario run once per session, all at once (about 2, 3 and 10 s of CPU):
    maze -> (the new file, the scenario's exit code and output)."""
    out = tmp_path_factory.mktemp("golden")

    def run(maze):
        path = out / f"{maze}.mcap"
        r = subprocess.run(command(maze, str(path)), cwd=ROOT, capture_output=True, text=True, timeout=600)
        return maze, (path, r.returncode, (r.stdout + r.stderr).strip())

    with ThreadPoolExecutor(len(MAZES)) as pool:
        return dict(pool.map(run, MAZES))


@pytest.mark.parametrize("maze", MAZES)
def test_golden_scenario_re_records_byte_for_byte(maze, rerecorded):
    path, code, output = rerecorded[maze]
    assert path.is_file(), f"{' '.join(command(maze, str(path)))} wrote nothing (exit {code}): {output}"
    assert code == 0, f"the golden run of {maze} did not leave the maze without a collision: {output}"
    difference = first_difference(str(golden(maze)), str(path))
    if difference is not None:
        summary = (output.splitlines() or [""])[0]
        pytest.fail(f"re-recording recordings/{maze}.mcap gives other bytes (the scenario: exit {code}, {summary}):\n"
                    f"{difference}\n{BLESS}", pytrace=False)


def _gain_diff(recorded: dict, current: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(recorded) | set(current)):
        a, b = recorded.get(k, "(absent)"), current.get(k, "(absent)")
        if isinstance(a, dict) and isinstance(b, dict):
            out += _gain_diff(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: {json.dumps(a)} in the recording, {json.dumps(b)} in brain/params.json")
    return out


@pytest.mark.parametrize("maze", MAZES)
def test_brain_params_json_holds_the_gains_the_goldens_were_made_with(maze):
    """Replay takes its gains from the recording, so without this a changed gain would pass."""
    recorded = json.loads(metadata(str(golden(maze)))["hexwire"]["brain_params"])
    current = brain_params.load()  # brain/params.json, as `hexwire scenario` reads it
    diff = _gain_diff(recorded, current)
    if diff:
        pytest.fail(f"brain/params.json is not what recordings/{maze}.mcap was made with: {'; '.join(diff)}; {BLESS}",
                    pytrace=False)


@pytest.mark.parametrize("maze", MAZES)
def test_golden_log_times_start_at_the_fixed_epoch_and_stamps_stay_simulated(maze):
    text, epoch_ns = sim_log_time_epoch()
    assert text == schemas.load("keys.json")["recording"]["sim_log_time_epoch"] == "2026-01-01T00:00:00Z"
    assert epoch_ns == 1_767_225_600 * 10**9
    contents = read(str(golden(maze)))
    meta = contents.metadata["hexwire"]
    assert (meta["log_time_epoch"], meta["log_time_epoch_ns"]) == (text, str(epoch_ns))
    assert contents.messages[0].log_time == epoch_ns
    last = -1
    for m in contents.messages:
        if is_foxglove_topic(m.topic):  # derived from the message before it (record/foxglove.py): its log time
            assert m.log_time == m.publish_time == last
            continue
        stamp = json.loads(m.data)["stamp_ns"]
        assert m.publish_time == stamp < epoch_ns  # simulated time, inside and out
        assert 0 <= m.log_time - epoch_ns - stamp < 1_000  # the epoch + simulated time, made strictly increasing
        assert m.log_time > last
        last = m.log_time
