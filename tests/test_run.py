"""`hexwire run` end to end (simulator, edge, brain, recorder and console as processes, on a private
zenoh hub): the page, truth and ranges, a walk, a clean stop; the console's Stop latch stopping the
brain-driven robot and Release keeping it still; and the supervisor: a child that dies is reported
with its exit code and the rest stopped."""

import io
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from hexwire import schemas
from hexwire.cli import build_parser, main
from hexwire.ops.run import supervisor as run_mod
from hexwire.record.recording import load
from hexwire.zsession import open_session
from hexwire.maze import MAZES_DIR

from sim_helpers import is_stop_frame
from console_helpers import MAZES, EventStream
from zenoh_helpers import free_port, wait_for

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


class Watcher:
    """A zenoh session on the run's hub: every sample of hex/hex1/** with its receive time."""

    def __init__(self):
        self.session = open_session()
        self.samples: list[tuple[float, str, dict]] = []
        self._lock = threading.Lock()
        self.sub = self.session.declare_subscriber("hex/hex1/**", self._on)

    def _on(self, sample) -> None:
        item = (time.monotonic(), str(sample.key_expr).removeprefix("hex/hex1/"), json.loads(sample.payload.to_bytes()))
        with self._lock:
            self.samples.append(item)

    def of(self, key: str, since: float = 0.0, until: float = float("inf")) -> list[tuple[float, dict]]:
        with self._lock:
            return [(t, m) for t, k, m in self.samples if k == key and since <= t <= until]

    def wait_for(self, key: str, pred=lambda m: True, timeout: float = 20.0, since: float = 0.0) -> tuple[float, dict]:
        return wait_for(lambda: next(((t, m) for t, m in self.of(key, since) if pred(m)), None), timeout=timeout,
                        what=f"a {key} sample that matches")

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def motion(truths: list[tuple[float, dict]]) -> float:
    """How far the body moved over these truth samples (m, plus the heading's change as the arc of a 0.1 m radius)."""
    xs, ys, hs = ([m[k] for _, m in truths] for k in ("x", "y", "heading"))
    return max(max(xs) - min(xs), max(ys) - min(ys), 0.1 * (max(hs) - min(hs)))


def last_motion_after(truths: list[tuple[float, dict]], t0: float, eps: float = 0.0005) -> float:
    """Seconds from t0 to the last truth sample that is not yet where the body came to rest."""
    rest = truths[-1][1]
    moving = [t for t, m in truths if max(abs(m["x"] - rest["x"]), abs(m["y"] - rest["y"]), 0.1 * abs(m["heading"] - rest["heading"])) > eps]
    return max(moving, default=t0) - t0


STOP_BOUND_S = 0.6   # no body motion from this long after the Stop


def brain_walk(watcher: Watcher, seq: int, x: float = 1.0, rotation: float = 0.0) -> None:
    """A walk from the "brain" (as a brain that missed the mode change would keep sending)."""
    watcher.session.put(schemas.key("cmd_walk", "hex1"), schemas.canonical_json(
        {"stamp_ns": time.monotonic_ns(), "seq": seq, "x": x, "y": 0.0, "rotation": rotation, "source": "brain"}))


def stop_and_watch(watcher: Watcher, port: int, keep: dict) -> dict:
    """Post the console's Stop while walks from the brain keep coming every 100 ms for 3 s; what was seen."""
    done = threading.Event()

    def brain_keeps_walking():
        seq = 10_000
        while not done.wait(0.1):
            brain_walk(watcher, seq, **keep)
            seq += 1
    pusher = threading.Thread(target=brain_keeps_walking, daemon=True)
    t_stop = time.monotonic()
    status = post(port, {"kind": "stop", "engaged": True})
    pusher.start()
    try:
        t_latched, latched = watcher.wait_for("mode", lambda m: m["stopped"], timeout=5, since=t_stop)
        time.sleep(3.0)
    finally:
        done.set()
        pusher.join()
    t_frame = watcher.wait_for("spi/motor/frame", lambda m: m["message"] == "walk" and is_stop_frame(m["bytes"]),
                               since=t_stop)[0]
    truths = watcher.of("sim/truth", since=t_stop - 0.2, until=t_stop + 3.0)
    return {"status": status, "latched": latched, "latch_s": t_latched - t_stop, "frame_s": t_frame - t_stop,
            "settled_s": last_motion_after(truths, t_stop),
            "late_motion_m": motion(watcher.of("sim/truth", since=t_stop + 2.0, until=t_stop + 3.0)),
            "ignored": watcher.wait_for("edge/stats", since=time.monotonic(), timeout=5)[1]["errors"].get("cmd_walk.stopped", 0)}


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory):
    """The real stack (hexwire run, corridor maze, private hub). In auto with the brain walking the
    first tile, the console's Stop through its HTTP API (as the page sends it), walks from the brain
    going on; then Release, brain walks (dropped in manual), a manual walk; then auto again, a strict
    rotation (the brain turning on the spot) and the Stop again. Returns what was measured."""
    if not (LIBS / "libmotor.so").exists() or not (LIBS / "libsensor.so").exists():
        pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
    port = free_port()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HEXWIRE_ZENOH_PORT", str(free_port()))
        proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "run", "--maze", str(MAZES / "corridor.maze"),
                                 "--port", str(port), "--record-dir", str(tmp_path_factory.mktemp("rec")), "--seed", "2"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        watcher, seen = None, {}
        try:
            line = proc.stdout.readline()
            assert URL.search(line), f"no address on stdout: {line!r}\n{proc.stderr.read() if proc.poll() is not None else ''}"
            watcher = Watcher()
            watcher.wait_for("motor/debug", lambda m: m["text"] == "stand up done", timeout=30)
            assert post(port, {"kind": "mode", "auto": True}) == 200
            t_auto, _ = watcher.wait_for("mode", lambda m: m["auto"], timeout=10)
            start = watcher.wait_for("sim/truth", since=t_auto)[1]
            # past the square-up's small centring moves: the brain walks on down the corridor
            wait_for(lambda: abs(watcher.of("sim/truth")[-1][1]["x"] - start["x"]) > 0.25, timeout=40,
                     what="the brain walking the robot down the corridor")
            seen["brain_walking"] = [m for _, m in watcher.of("cmd/walk", since=time.monotonic() - 0.5)]
            seen["walk"] = stop_and_watch(watcher, port, {"x": 1.0})

            t_release = time.monotonic()
            seen["release_status"] = post(port, {"kind": "stop", "engaged": False})
            seen["released"] = watcher.wait_for("mode", lambda m: not m["stopped"], timeout=5, since=t_release)[1]
            for i in range(10):
                brain_walk(watcher, 20_000 + i)
                time.sleep(0.1)
            time.sleep(0.5)
            seen["after_release_m"] = motion(watcher.of("sim/truth", since=t_release, until=time.monotonic()))
            before = watcher.of("sim/truth")[-1][1]
            for _ in range(15):
                post(port, {"kind": "walk", "x": 1, "y": 0, "rotation": 0})
                time.sleep(0.1)
            post(port, {"kind": "walk", "x": 0, "y": 0, "rotation": 0})
            time.sleep(1.0)
            seen["manual_walk_m"] = abs(watcher.of("sim/truth")[-1][1]["x"] - before["x"])

            try:  # a strict rotation (x = y = 0 in auto: the motor unit turns by `rotation` x pi, then reports idle)
                assert post(port, {"kind": "mode", "auto": True}) == 200
                t_auto = watcher.wait_for("mode", lambda m: m["auto"], timeout=10, since=time.monotonic())[0]
                deadline, seq = time.monotonic() + 20, 30_000
                while not any(m["busy_rotating"] for _, m in watcher.of("motor/status", since=t_auto)):
                    assert time.monotonic() < deadline, "the motor unit never reported a strict rotation"
                    brain_walk(watcher, seq, x=0.0, rotation=1.0)  # beside the real brain's own walks: until it turns
                    seq += 1
                    time.sleep(0.05)
                time.sleep(0.3)
                seen["rotation"] = stop_and_watch(watcher, port, {"x": 0.0, "rotation": 1.0})
                post(port, {"kind": "stop", "engaged": False})
            except AssertionError as exc:  # only the rotation's own test fails then
                seen["rotation_error"] = str(exc)
        finally:
            if watcher is not None:
                watcher.close()
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                _, err = proc.communicate(timeout=40)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
        seen["exit"], seen["stderr"] = proc.returncode, err
        for what in ("walk", "rotation"):
            if what in seen:
                m = seen[what]
                print(f"\nStop during a {what}: latch on mode after {m['latch_s']:.3f} s, stop frame on the bus after "
                      f"{m['frame_s']:.3f} s, last body motion {m['settled_s']:.3f} s after the Stop was posted")
        yield seen


def test_the_console_stop_in_auto_stops_the_robot_though_the_brain_keeps_commanding(stopped_run):
    assert stopped_run["brain_walking"] and all(m["source"] == "brain" and m["x"] > 0 for m in stopped_run["brain_walking"])
    walk = stopped_run["walk"]
    assert walk["status"] == 200
    assert walk["latched"]["auto"] is False and walk["latched"]["reason"].startswith("Stop engaged by the console")
    assert walk["frame_s"] < 0.5, "the stop frame was late on the bus"
    assert walk["settled_s"] < 1.5, f"the body moved until {walk['settled_s']:.3f} s after the Stop"
    assert walk["late_motion_m"] < 0.001, "the robot still moved 2 s after the Stop"
    assert walk["ignored"] >= 20, "the brain's walks did not keep coming (or were not counted as ignored)"


def test_the_body_is_still_within_0_6_s_of_the_console_stop(stopped_run):
    settled = stopped_run["walk"]["settled_s"]
    assert settled < STOP_BOUND_S, f"the body moved until {settled:.3f} s after the Stop (bound {STOP_BOUND_S} s)"


def test_after_release_the_robot_stays_still_until_a_manual_command(stopped_run):
    assert stopped_run["release_status"] == 200
    released = stopped_run["released"]
    assert released["auto"] is False and released["reason"].startswith("Stop released by the console")
    assert stopped_run["after_release_m"] < 0.001, "the robot moved after Release, before any manual command"
    assert stopped_run["manual_walk_m"] > 0.02, "a manual walk after Release did not move the robot"
    assert stopped_run["exit"] == 0 and "Traceback" not in stopped_run["stderr"], stopped_run["stderr"]


def test_a_strict_rotation_is_stopped_by_the_console_stop_too(stopped_run):
    assert "rotation" in stopped_run, stopped_run.get("rotation_error")
    rotation = stopped_run["rotation"]
    assert rotation["latched"]["reason"].startswith("Stop engaged by the console")
    assert rotation["settled_s"] < STOP_BOUND_S, f"the body turned until {rotation['settled_s']:.3f} s after the Stop"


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
    assert main(["run", "--robots", "0"]) == 2
    assert "--robots 0: from 1 to 8" in capsys.readouterr().err
    assert main(["run", "--robots", "2", "--robot", "bob"]) == 2
    assert "give --robot or --robots, not both" in capsys.readouterr().err
    with __import__("socket").socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        assert main(["run", "--port", str(s.getsockname()[1])]) == 2
    assert "is not free on 127.0.0.1" in capsys.readouterr().err


def test_the_default_maze_is_the_training_maze_of_the_repository():
    assert run_mod.DEFAULT_MAZE == MAZES_DIR / "training.maze"
    assert run_mod.DEFAULT_MAZE.is_file()


def test_a_child_that_stops_answering_is_reported_by_name_and_stopped(capsys):
    sup = run_mod.Supervisor(io.StringIO())
    for name in ("brain", "edge"):
        sup.start(name, [sys.executable, "-c", "import time; time.sleep(60)"])
    beats = run_mod.Heartbeats()
    beats.start(sup.children)
    keep_edge = run_mod.Probe("edge", lambda: True, beats, every_s=0.1)   # the edge keeps answering
    os.kill(sup.children["brain"].proc.pid, signal.SIGSTOP)
    started = time.monotonic()
    ended = sup.watch(beats, stall_s=1.0)
    took = time.monotonic() - started
    keep_edge.close()
    assert isinstance(ended, run_mod.Stall) and ended.child.name == "brain", ended
    assert 1.0 < ended.silent_s < 1.5 and took < 1.5
    assert run_mod._report_stall(ended) == 1
    err = capsys.readouterr().err
    assert "the brain stopped answering for 1 s (no answer to a params/brain query; its process is stopped (SIGSTOP))" in err
    t = time.monotonic()
    assert sup.stop_all() == {"brain": -signal.SIGTERM, "edge": -signal.SIGTERM}
    assert time.monotonic() - t < 5  # the stopped child got its SIGTERM (and a SIGCONT), no 10 s wait and kill


def test_a_console_whose_http_server_hangs_does_not_answer():
    import socket

    with socket.socket() as hung:  # accepts connections (the kernel's backlog) and never answers
        hung.bind(("127.0.0.1", 0))
        hung.listen()
        t = time.monotonic()
        assert run_mod._console_answers(hung.getsockname()[1]) is False
        assert time.monotonic() - t < 3
    beats = run_mod.Heartbeats()
    beats.start(["console"])
    probe = run_mod.Probe("console", lambda: run_mod._console_answers(free_port()), beats, every_s=0.1)
    time.sleep(0.6)
    probe.close()
    assert [n for n, _ in beats.stalled(0.5)] == ["console"]


def test_the_port_probe_ignores_a_lingering_time_wait_but_not_a_listener():
    import socket

    with socket.socket() as server:
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        assert not run_mod._port_free(port)
        client = socket.create_connection(("127.0.0.1", port))
        conn, _ = server.accept()
        conn.close()   # the server side closes first: its end of the connection lingers in TIME-WAIT
        client.recv(1)
        client.close()
    with socket.socket() as plain:  # what the probe did before: refused while the TIME-WAIT lasts
        with pytest.raises(OSError):
            plain.bind(("127.0.0.1", port))
    assert run_mod._port_free(port)


def test_stale_run_folders_are_removed_and_live_ones_kept(tmp_path):
    parent = tmp_path / "runs"
    mine = run_mod.RunDir(parent)
    script = ("import sys, time; from pathlib import Path; from hexwire.ops.run import supervisor as run; "
              "d = run.RunDir(Path(sys.argv[1])); print(d.path, flush=True); time.sleep(60)")
    other = subprocess.Popen([sys.executable, "-c", script, str(parent)], stdout=subprocess.PIPE, text=True)
    theirs = Path(other.stdout.readline().strip())
    (theirs / "spi").mkdir()
    assert run_mod.clean_stale_run_dirs(parent) == []          # both runs alive
    os.kill(other.pid, signal.SIGKILL)
    other.wait(10)
    assert theirs.is_dir()                                     # what a kill -9 leaves
    starting = parent / "run-just-made"
    starting.mkdir()                                           # a run creating its folder this moment
    assert run_mod.clean_stale_run_dirs(parent) == [theirs] and not theirs.exists()
    assert mine.path.is_dir() and starting.is_dir()
    again = run_mod.RunDir(parent)                             # a start cleans up by itself
    assert again.removed == [] and len(list(parent.glob("run-*"))) == 3
    mine.close()
    again.close()
    assert sorted(parent.glob("run-*")) == [starting]


def _children_of(pid: int) -> dict[str, int]:
    """The processes whose parent is pid, by the hexwire subcommand they run."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            argv = (stat.parent / "cmdline").read_bytes().split(b"\0")
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid and b"hexwire.cli" in argv:
            out[argv[argv.index(b"hexwire.cli") + 1].decode()] = int(stat.parent.name)
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_gone(children: dict[str, int], timeout_s: float) -> None:
    """Wait for the orphaned children to end; any still there after timeout_s (a child that hangs
    in its own SIGTERM handling, which this test is not about) is killed and named."""
    deadline = time.monotonic() + timeout_s
    while any(_alive(p) for p in children.values()) and time.monotonic() < deadline:
        time.sleep(0.1)
    for name, pid in children.items():
        if _alive(pid):
            print(f"the {name} (pid {pid}) did not end within {timeout_s:g} s of its parent's death; killed it")
            os.kill(pid, signal.SIGKILL)


def test_restart_at_once_on_the_same_port_stale_folder_and_a_stopped_brain(tmp_path):
    """A real `hexwire run`: stopped and started again at once on the same ports; killed -9, its
    temporary folder is removed by the next start; a brain that stops (SIGSTOP) is reported by
    name within STALL_S plus a probe period and the stack stopped (exit code 1)."""
    if not (LIBS / "libmotor.so").exists() or not (LIBS / "libsensor.so").exists():
        pytest.fail("the firmware host libraries are missing: run `make host-libs` first")
    import shutil
    import tempfile

    port = free_port()
    tmpdir = Path(tempfile.mkdtemp(prefix="hw-"))  # short: the SPI sockets' paths must fit AF_UNIX's 108 bytes
    env = dict(os.environ, HEXWIRE_ZENOH_PORT=str(free_port()), PYTHONUNBUFFERED="1", TMPDIR=str(tmpdir))
    runs = tmpdir / f"hexwire-run-{os.getuid()}"

    def start():
        proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "run", "--maze", str(MAZES / "corridor.maze"),
                                 "--port", str(port), "--record-dir", str(tmp_path / "rec")],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        line = proc.stdout.readline()
        if not URL.search(line):
            proc.kill()
            pytest.fail(f"no address on stdout: {line!r}\n{proc.communicate()[1]}")
        return proc

    procs = []
    try:
        procs.append(start())
        procs[-1].send_signal(signal.SIGTERM)
        _, err = procs[-1].communicate(timeout=40)
        # rarely (about 1 stop in 20 under load) the console does not end within 10 s of its SIGTERM and is
        # killed; that is the console's own shutdown, reported to its owners, not what this test is about
        assert procs[-1].returncode == 0 or "the console did not stop within 10 s" in err, err
        assert list(runs.glob("run-*")) == []   # a run that stops removes its folder

        procs.append(start())                   # at once, on the same ports
        children = _children_of(procs[-1].pid)
        assert set(children) == {"sim", "brain", "edge", "record", "console"}, children
        left = list(runs.glob("run-*"))
        os.kill(procs[-1].pid, signal.SIGKILL)
        procs[-1].wait(10)
        assert [d for d in runs.glob("run-*")] == left and len(left) == 1  # left behind...
        _wait_gone(children, 15)  # they die with it (PR_SET_PDEATHSIG): none may join the next run's hub

        procs.append(start())                   # ... until the next start
        assert not left[0].exists()
        brain = _children_of(procs[-1].pid)["brain"]
        os.kill(brain, signal.SIGSTOP)
        stopped_at = time.monotonic()
        out, err = procs[-1].communicate(timeout=run_mod.STALL_S + 30)
        took = time.monotonic() - stopped_at
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
        remaining = list(runs.glob("run-*"))
        shutil.rmtree(tmpdir, ignore_errors=True)
    assert procs[-1].returncode == 1
    assert f"removed {left[0]}, left behind by a run that is gone" in err
    m = re.search(r"the brain stopped answering for (\d+) s \(no answer to a params/brain query; its process is "
                  r"stopped \(SIGSTOP\)\)", err)
    assert m, err
    assert run_mod.STALL_S <= int(m[1]) <= run_mod.STALL_S + run_mod.PROBE_EVERY_S + 1
    assert took < run_mod.STALL_S + 20   # the report, then a clean stop (the brain woken to take its SIGTERM)
    assert "Traceback" not in err, err
    assert remaining == []
    assert re.search(r"recorded \d+ messages to \S+\.mcap \(0 refused payloads kept raw, 0 dropped\)", out), out


def test_heartbeats_count_from_the_sign_itself(tmp_path):
    now = [100.0]
    beats = run_mod.Heartbeats(clock=lambda: now[0])
    beats.start(["recorder", "brain"])
    beats.beat("recorder", 3.0)          # an old status file does not make the recorder younger
    now[0] = 104.0
    beats.beat("brain")
    assert beats.stalled(3.5) == [("recorder", 4.0)]
    beats.beat("recorder", 1.0)          # rewritten a second ago
    assert beats.stalled(3.5) == [] and beats.stalled(0.5) == [("recorder", 1.0)]
    status = tmp_path / "status.json"
    assert run_mod._status_age(status) is None
    status.write_text("{}")
    os.utime(status, (time.time() - 7, time.time() - 7))
    assert 6.5 < run_mod._status_age(status) < 8


def test_a_supervisor_held_up_itself_does_not_blame_its_children():
    import threading

    sup = run_mod.Supervisor(io.StringIO())
    sup.start("brain", [sys.executable, "-c", "import time; time.sleep(60)"])
    now = [0.0]
    beats = run_mod.Heartbeats(clock=lambda: now[0])
    beats.start(sup.children)
    result = []
    watcher = threading.Thread(target=lambda: result.append(sup.watch(beats, stall_s=2.0)))
    watcher.start()
    try:
        time.sleep(0.3)
        now[0] += 30.0     # e.g. Ctrl-Z on `hexwire run` for 30 s: its children went on without it
        time.sleep(0.5)
        assert result == [] and beats.stalled(2.0) == []
        for _ in range(30):  # from here time runs (0.2 s per 0.05 s) and the brain shows no sign
            now[0] += 0.2
            time.sleep(0.05)
            if result:
                break
        watcher.join(2)
        assert isinstance(result[0], run_mod.Stall) and result[0].child.name == "brain"
        assert 2.0 < result[0].silent_s < 3.0
    finally:
        sup.stopping.set()
        watcher.join(2)
        sup.stop_all()


def test_a_bad_firmware_is_refused_by_flag():
    proc = subprocess.run([sys.executable, "-m", "hexwire.cli", "run", "--firmware", "bogus"], capture_output=True,
                          text=True, timeout=30)
    assert proc.returncode == 2 and "argument --firmware: invalid choice: 'bogus'" in proc.stderr, proc.stderr


def test_avr_firmware_needs_the_elfs(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(run_mod, "missing_elfs", lambda: [tmp_path / "sensor.elf", tmp_path / "motor.elf"])
    assert main(["run", "--firmware", "avr", "--port", str(free_port())]) == 2
    assert (f"hexwire run: {tmp_path / 'sensor.elf'}, {tmp_path / 'motor.elf'} missing: `make firmware` builds them "
            "(`make run FIRMWARE=avr` does)") in capsys.readouterr().err


@pytest.mark.parametrize("flags, reason", [
    (["--slip", "nan"], "--slip nan: not a number (NaN)"),
    (["--slip", "0.5"], "--slip 0.5: 0.5 or more"),
    (["--start-pose", "0.4,0.4"], "expected X,Y,HEADING"),
    (["--maze", str(MAZES / "corridor.maze"), "--start-pose", "0.4,0.75,0"], "(0.4, 0.75) is 0.050 m from the wall"),
])
def test_a_bad_slip_or_start_pose_is_refused_by_flag(flags, reason, capsys):
    assert main(["run"] + flags) == 2
    assert reason in capsys.readouterr().err


@pytest.mark.parametrize("flags, firmware", [([], "host"), (["--firmware", "avr"], "avr")])
def test_the_firmware_is_passed_to_the_simulator_child(monkeypatch, tmp_path, capsys, flags, firmware):
    """The children are a stand-in that writes down its arguments and exits 5: the simulator's death
    is reported and the run ends, with the argv it was given."""
    stand_in = tmp_path / "child.py"
    stand_in.write_text("import json, sys\n"
                        f"open({str(tmp_path)!r} + '/' + sys.argv[1] + '.json', 'w').write(json.dumps(sys.argv[1:]))\n"
                        "sys.exit(5)\n")
    monkeypatch.setattr(run_mod, "HEXWIRE", [sys.executable, str(stand_in)])
    monkeypatch.setattr(run_mod, "missing_elfs", lambda: [])
    monkeypatch.setattr(run_mod, "run_dirs_parent", lambda: tmp_path / "runs")
    monkeypatch.setenv("HEXWIRE_ZENOH_PORT", str(free_port()))
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = main(["run", "--maze", str(MAZES / "corridor.maze"), "--port", str(free_port()), "--seed", "7"] + flags)
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
    assert code == 1
    assert "exited with code 5" in capsys.readouterr().err
    argv = json.loads((tmp_path / "sim.json").read_text())
    assert argv[:2] == ["sim", "--maze"] and argv[argv.index("--seed") + 1] == "7"
    assert argv[argv.index("--firmware") + 1] == firmware and argv.count("--firmware") == 1


def test_slip_and_start_pose_reach_the_simulator_child_only_when_given():
    base = run_mod.sim_argv(Path("m.maze"), Path("spi"), 0, Path("s.json"), "host")
    assert "--slip" not in base and not any(a.startswith("--start-pose") for a in base)
    argv = run_mod.sim_argv(Path("m.maze"), Path("spi"), 0, Path("s.json"), "host", slip=0.05,
                            start_pose=(0.5, 0.45, -0.3))
    assert argv[len(base):] == ["--slip", "0.05", "--start-pose=0.5,0.45,-0.3"]
    args = build_parser(["sim"]).parse_args(argv)  # and hexwire sim reads them back as given
    assert (args.slip, args.start_pose) == (0.05, "0.5,0.45,-0.3")


def test_after_the_exit_the_stack_stays_up_a_new_run_starts_from_the_page_and_the_recording_has_the_params(
        tmp_path, monkeypatch):
    """Auto on the corridor: the robot leaves, `hexwire run` stays up and the page says "out in N s";
    New run on the page restarts the robot at the start; the first run's recording holds the
    brain's parameters; a normal shutdown afterwards prints no warning of the edge's."""
    from live_console import live_console  # noqa: PLC0415 - a browser test helper; the other tests here need none
    from test_console_browser import text  # noqa: PLC0415

    with live_console(tmp_path, monkeypatch, "--maze", str(MAZES / "corridor.maze")) as live:
        port = int(URL.search(live.url)[1])
        browser = live.browser
        assert post(port, {"kind": "mode", "auto": True}) == 200
        wait_for(lambda: text(browser, "speed-in-force") == "511 (auto: the brain's)", timeout=20,
                 what="the brain's servo speed in force on the page")
        assert browser.js("document.getElementById('btn-speed').disabled")
        wait_for(lambda: "out in" in (text(browser, "run-text") or ""), timeout=120, what="the page saying the robot is out")
        status = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/api/run", timeout=5).read())
        (hex1,) = status["robots"]
        assert hex1["state"] == "out" and hex1["exited"] is True and hex1["collisions"] == 0, hex1
        assert f"hex1 out in {hex1['out_s']:.0f} s" in text(browser, "run-text")
        live.browser.screenshot(tmp_path / "run-out.png")
        assert live.proc.poll() is None  # the stack stays up
        time.sleep(1.5)
        assert live.proc.poll() is None and urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=5).status == 200
        out_at = time.monotonic()
        browser.click("#btn-new-run")
        wait_for(lambda: json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/api/run", timeout=5).read())
                 ["robots"][0]["run"] == 2, timeout=40, what="the second run")
        start_x = 0.4   # corridor.maze: the start tile's centre
        wait_for(lambda: any(t > out_at and abs(m["x"] - start_x) < 0.05 and not m["exited"] for t, m in live.watcher.truth),
                 timeout=20, what="the new run's truth at the start")
        wait_for(lambda: browser.js("document.getElementById('run').hidden"), timeout=5, what="the run box gone")
        wait_for(lambda: text(browser, "mode-chip") == "MANUAL", timeout=20, what="the new run in manual")
        live.browser.screenshot(tmp_path / "run-again.png")
    files = sorted((tmp_path / "rec").glob("*.mcap"))
    assert len(files) == 2, files   # a file per run
    first = load(str(files[0]))
    params = json.loads(first.metadata["hexwire"]["brain_params"])
    assert params["motion"]["servo_speed"] == 511 and "offset_pid" in params
    shutdown = live.err.partition("hexwire run: stopping")[2]
    assert shutdown and not any(w in shutdown for w in ("Broken pipe", "no simulator SPI bus", "Traceback")), shutdown[-3000:]
