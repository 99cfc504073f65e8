"""`hexwire run` end to end (simulator, edge, brain, recorder and console as processes, on a private
zenoh hub), and its supervisor: a child that dies is reported with its exit code and the rest stopped."""

import io
import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from hexwire.cli import main
from hexwire.console import run as run_mod
from hexwire.console.recording import load

from console_helpers import MAZES, EventStream
from zenoh_helpers import free_port

LIBS = Path(__file__).resolve().parents[1] / "build" / "host"
URL = re.compile(r"http://127\.0\.0\.1:(\d+)/")


def post(port: int, body: dict) -> int:
    req = urllib.request.Request(f"http://127.0.0.1:{port}/api/command", json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=5) as r:
        return r.status


def test_hexwire_run_brings_the_robot_up_serves_the_console_and_stops_cleanly(tmp_path):
    if not (LIBS / "libmotor.so").exists() or not (LIBS / "libsensor.so").exists():
        pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
    port = free_port()
    env = dict(os.environ, HEXWIRE_ZENOH_PORT=str(free_port()), PYTHONUNBUFFERED="1")
    started = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "run", "--maze", str(MAZES / "corridor.maze"),
                             "--port", str(port), "--record-dir", str(tmp_path / "rec"), "--seed", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert URL.search(line), f"no address on stdout: {line!r}\n{proc.stderr.read() if proc.poll() is not None else ''}"
        assert int(URL.search(line)[1]) == port
        up_s = time.monotonic() - started
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as r:
            assert r.status == 200 and b"console.js" in r.read()
        state = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=5).read())
        assert {"edge", "brain", "recorder", "console"} <= set(state["alive"]), state["alive"]

        stream = EventStream(port)
        first = stream.wait_for(lambda e: e["type"] == "msg" and e["name"] == "sim_truth", timeout=10, what="truth")
        stream.wait_for(lambda e: e["type"] == "msg" and e["name"] == "sensor_ranges", timeout=10, what="ranges")
        stream.wait_for(lambda e: e["type"] == "msg" and e["name"] == "motor_debug" and e["msg"]["text"] == "stand up done",
                        timeout=20, what="the motor unit standing up")
        for _ in range(15):   # hold "forward" for 1.5 s, as the page does
            assert post(port, {"kind": "walk", "x": 1, "y": 0, "rotation": 0}) == 200
            time.sleep(0.1)
        post(port, {"kind": "walk", "x": 0, "y": 0, "rotation": 0})
        moved = stream.wait_for(lambda e: e["type"] == "msg" and e["name"] == "sim_truth"
                                and abs(e["msg"]["x"] - first["msg"]["x"]) + abs(e["msg"]["y"] - first["msg"]["y"]) > 0.02,
                                timeout=10, what="the robot walking")
        assert moved["msg"]["collisions"] == 0
        stream.close()

        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=40)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err, err
    files = re.findall(r"recorded \d+ messages to (\S+\.mcap)", out)
    assert len(files) == 1, out
    rec = load(files[0])   # refuses a file that was not finished
    names = {r.name for r in rec.records}
    assert {"sim_truth", "sensor_ranges", "mode", "cmd_walk"} <= names
    assert any(r.name == "cmd_walk" and r.message["source"] == "console" and r.message["x"] == 1 for r in rec.records)
    assert rec.metadata["hexwire"]["maze"] == "corridor"
    print(f"hexwire run: up after {up_s:.1f} s")


def test_a_child_that_dies_is_reported_and_the_rest_are_stopped(capsys):
    log = io.StringIO()
    sup = run_mod.Supervisor(log)
    sup.start("brain", [sys.executable, "-c", "import time; time.sleep(60)"])
    sup.start("edge", [sys.executable, "-c", "import sys, time; print('bus gone', flush=True); time.sleep(0.3); sys.exit(3)"])
    died = sup.watch()
    assert died.name == "edge"
    assert run_mod._report_exit(died, Path("/nonexistent")) == 1
    codes = sup.stop_all()
    assert codes == {"brain": -signal.SIGTERM, "edge": 3}
    assert "the edge exited with code 3" in capsys.readouterr().err
    assert "[edge] bus gone" in log.getvalue()


def test_the_report_names_the_exit_code_and_the_last_words(capsys):
    sup = run_mod.Supervisor(io.StringIO())
    child = sup.start("recorder", [sys.executable, "-c", "import sys; print('disk full'); sys.exit(4)"])
    child.proc.wait(10)
    child.stop()
    assert run_mod._report_exit(child, Path("/nonexistent")) == 1
    err = capsys.readouterr().err
    assert "the recorder exited with code 4" in err and "disk full" in err


def test_bad_arguments_name_what_is_wrong(capsys, tmp_path):
    assert main(["run", "--maze", str(tmp_path / "nowhere.maze")]) == 2
    assert f"maze file {tmp_path / 'nowhere.maze'} does not exist" in capsys.readouterr().err
    assert main(["run", "--robot", "HEX"]) == 2
    assert "only lowercase letters" in capsys.readouterr().err
    with __import__("socket").socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        assert main(["run", "--port", str(s.getsockname()[1])]) == 2
    assert "is not free on 127.0.0.1" in capsys.readouterr().err


def test_the_default_maze_is_the_shared_training_maze():
    assert run_mod.DEFAULT_MAZE == Path(__file__).resolve().parents[2] / "shared" / "mazes" / "training.maze"
    assert run_mod.DEFAULT_MAZE.is_file()
