"""What the live benchmarks share to run the stack as real processes: a free loopback port,
children whose output goes to a log file (a pipe nobody reads would stall a child once full), and
their stop."""

from __future__ import annotations

import socket
import subprocess
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(argv: list[str], log_dir: str, name: str, env: dict | None = None) -> subprocess.Popen:
    """argv as a child logging to LOG_DIR/NAME.log (its path in the child's log_path)."""
    path = Path(log_dir) / f"{name}.log"
    with open(path, "w") as log:
        p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env)
    p.log_path = path
    return p


def stop(p: subprocess.Popen, grace_s: float = 15.0) -> None:
    """SIGTERM, then SIGKILL after grace_s."""
    if p.poll() is None:
        p.terminate()
    try:
        p.wait(grace_s)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
