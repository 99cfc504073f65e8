"""Progress bars (issue 13): long work draws one on stderr when stderr is a terminal, and writes
nothing of it otherwise (pipes, logs, CI). The terminal is a real pseudo-terminal with a size."""

import fcntl
import os
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEXWIRE = [sys.executable, "-m", "hexwire.cli"]
CORRIDOR_MCAP = REPO / "recordings" / "corridor.mcap"
CORRIDOR_MAZE = REPO / "mazes" / "corridor.maze"


def run_on_a_terminal(argv: list[str]) -> tuple[int, bytes, bytes]:
    """(exit code, stdout from a pipe, what the terminal on stderr showed)"""
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=slave, cwd=REPO)
    os.close(slave)
    shown = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the terminal's other side is closed
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    out = proc.stdout.read()
    return proc.wait(timeout=120), out, shown


def test_replay_draws_a_bar_on_a_terminal_and_keeps_stdout_one_document():
    code, out, shown = run_on_a_terminal(HEXWIRE + ["replay", str(CORRIDOR_MCAP), "--json"])
    assert code == 0, shown
    assert b"replay corridor.mcap:" in shown and b"msg" in shown and b"\r" in shown
    assert out.decode().lstrip().startswith("{") and b"\r" not in out


def test_replay_in_a_pipe_draws_nothing():
    proc = subprocess.run(HEXWIRE + ["replay", str(CORRIDOR_MCAP), "--json"], capture_output=True, cwd=REPO)
    assert proc.returncode == 0
    assert b"\r" not in proc.stderr and b"msg/s" not in proc.stderr


@pytest.mark.skipif(not (REPO / "build" / "host" / "libmotor.so").is_file(), reason="make host-libs")
def test_scenario_shows_simulated_time_on_a_terminal():
    code, out, shown = run_on_a_terminal(HEXWIRE + ["scenario", str(CORRIDOR_MAZE), "--timeout", "3", "--json"])
    assert code == 1  # not out of the maze in 3 s
    assert b"scenario corridor seed 0:" in shown and b"sim s" in shown
    proc = subprocess.run(HEXWIRE + ["scenario", str(CORRIDOR_MAZE), "--timeout", "3", "--json"],
                          capture_output=True, cwd=REPO)
    assert b"sim s" not in proc.stderr
