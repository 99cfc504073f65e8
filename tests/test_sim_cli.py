"""`hexwire sim` as a process: serves the sockets, publishes the truth on zenoh, and writes the
summary on SIGINT or at --duration; bad arguments are refused."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from hexwire import payload, schemas
from sim_helpers import MAZES, SocketClient, need_host_libs

SUMMARY_KEYS = {"maze", "seed", "exited", "sim_time_s", "collisions", "obstacle_contacts", "min_wall_clearance_m",
                "min_leg_clearance_m", "min_leg_clearance_pair",
                "path_length_m", "rms_center_offset_m", "optimal_path_m", "firmware", "slip", "start_pose"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def hexwire(*args, env=None, **kw):
    return subprocess.Popen([sys.executable, "-m", "hexwire.cli", "sim", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def wait_for(path, proc, timeout=20):
    end = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.02)


def test_runs_until_sigint_then_writes_the_summary_and_publishes_truth(tmp_path, monkeypatch):
    need_host_libs()
    import zenoh

    from hexwire.zsession import open_session

    port = free_port()
    monkeypatch.setenv("HEXWIRE_ZENOH_PORT", str(port))
    env = dict(os.environ)
    spi = tmp_path / "spi"
    proc = hexwire("--maze", str(MAZES / "corridor.maze"), "--spi-dir", str(spi), "--robot", "simtest",
                   "--summary", str(tmp_path / "summary.json"), "--rate", "4", env=env)
    try:
        wait_for(spi / "spi1.0.sock", proc)
        got = []
        session = open_session()
        sub = session.declare_subscriber(schemas.key("sim_truth", "simtest"), lambda s: got.append(bytes(s.payload.to_bytes())))
        client = SocketClient(spi)
        end = time.monotonic() + 20
        while len(got) < 5 and time.monotonic() < end:
            assert len(client.xfer("sensor", bytes(4))) == 4
            time.sleep(0.05)
        client.close()
        sub.undeclare()
        session.close()
        assert len(got) >= 5
        msgs = [payload.decode("sim_truth", p) for p in got]
        assert [m["seq"] for m in msgs] == sorted(m["seq"] for m in msgs)
        assert msgs[-1]["stamp_ns"] > msgs[0]["stamp_ns"]
        assert msgs[-1]["x"] == pytest.approx(0.4, abs=0.05) and not msgs[-1]["exited"]
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "stopped (SIGINT)" in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary) == SUMMARY_KEYS
    assert summary["maze"] == "corridor" and summary["seed"] == 0 and summary["exited"] is False
    assert summary["firmware"] == "host" and "host firmware" in err
    assert summary["optimal_path_m"] == pytest.approx(2.8) and summary["sim_time_s"] >= msgs[-1]["stamp_ns"] * 1e-9
    assert not (spi / "spi0.0.sock").exists()  # the sockets are removed on exit


def test_duration_with_a_zenoh_config_file_prints_the_summary(tmp_path):
    need_host_libs()
    conf = tmp_path / "zenoh.json5"
    conf.write_text(json.dumps({"mode": "peer", "listen": {"endpoints": [f"tcp/127.0.0.1:{free_port()}"]},
                                "scouting": {"multicast": {"enabled": False}}}))
    proc = hexwire("--maze", str(MAZES / "l-turn.maze"), "--spi-dir", str(tmp_path / "spi"), "--seed", "3",
                   "--duration", "1.5", "--rate", "20", "--zenoh-config", str(conf))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    summary = json.loads(out)
    assert set(summary) == SUMMARY_KEYS
    assert summary["seed"] == 3 and summary["maze"] == "l-turn"
    assert summary["sim_time_s"] == pytest.approx(1.5, abs=0.01)
    assert summary["collisions"] == 0 and summary["min_wall_clearance_m"] > 0.05


def test_truth_hz_sets_the_truth_rate(tmp_path, monkeypatch):
    need_host_libs()
    from hexwire.zsession import open_session

    monkeypatch.setenv("HEXWIRE_ZENOH_PORT", str(free_port()))
    session = open_session()  # the hub, before the simulator joins it
    got = []
    sub = session.declare_subscriber(schemas.key("sim_truth", "hex1"), lambda s: got.append(bytes(s.payload.to_bytes())))
    try:
        proc = hexwire("--maze", str(MAZES / "corridor.maze"), "--spi-dir", str(tmp_path / "spi"), "--truth-hz", "100",
                       "--rate", "2", "--duration", "3", env=dict(os.environ))
        out, err = proc.communicate(timeout=60)
    finally:
        sub.undeclare()
        session.close()
    assert proc.returncode == 0, err
    assert "at 100 Hz" in err
    stamps = [payload.decode("sim_truth", p)["stamp_ns"] for p in got]
    late = [s for s in stamps if s >= 1_000_000_000]  # after the first simulated second: the session is up
    gaps = sorted(b - a for a, b in zip(late, late[1:]))
    assert len(late) >= 150
    # every 10 ms of simulated time (the first server step at or after each multiple of 10 ms)
    assert gaps[len(gaps) // 2] == pytest.approx(10_000_000, abs=1_000_000)


@pytest.mark.parametrize("args, words", [
    (["--maze", str(MAZES / "corridor.maze"), "--truth-hz", "0"], "--truth-hz 0.0: must be above 0"),
    (["--maze", str(MAZES / "corridor.maze"), "--truth-hz", "nan"], "--truth-hz nan: must be above 0"),
    (["--maze", str(MAZES / "corridor.maze"), "--truth-hz", "5000"], "at most 1000"),
    (["--maze", "/nonexistent.maze"], "no such file"),
    (["--maze", str(MAZES / "corridor.maze"), "--rate", "0"], "rate 0.0: must be a positive number"),
    (["--maze", str(MAZES / "corridor.maze"), "--duration", "-1"], "--duration -1.0"),
    (["--maze", str(MAZES / "corridor.maze"), "--robot", "Hex One"], "robot id 'Hex One'"),
    (["--maze", str(MAZES / "corridor.maze"), "--summary", "/nonexistent/dir/s.json"], "its folder does not exist"),
    (["--maze", str(MAZES / "corridor.maze"), "--firmware", "bogus"], "argument --firmware: invalid choice: 'bogus'"),
    (["--maze", str(MAZES / "corridor.maze"), "--spi-gap-us", "-1"],
     "--spi-gap-us -1.0: the SPI master's inter-byte gap must be a non-negative number of microseconds"),
    (["--maze", str(MAZES / "corridor.maze"), "--spi-gap-us", "nan"], "--spi-gap-us nan: the SPI master's inter-byte gap"),
    (["--maze", str(MAZES / "corridor.maze"), "--spi-gap-us", "inf"], "--spi-gap-us inf: the SPI master's inter-byte gap"),
    (["--maze", str(MAZES / "corridor.maze"), "--spi-gap-us", "fast"], "argument --spi-gap-us: invalid float value"),
])
def test_bad_arguments_are_refused(tmp_path, args, words):
    proc = hexwire(*args, "--spi-dir", str(tmp_path / "spi"))
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and words in err, err


def test_bad_maze_file_names_line_and_column(tmp_path):
    bad = tmp_path / "bad.maze"
    bad.write_text("+--+\n|>x \n+--+\n")
    proc = hexwire("--maze", str(bad), "--spi-dir", str(tmp_path / "spi"))
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and f"{bad}:2:3: unexpected 'x'" in err
