"""The rig's child processes: each logs to a file (a pipe nobody reads would stall it once full),
and dies with the rig (PR_SET_PDEATHSIG, kept across `ip netns exec`'s exec), so a rig killed
hard leaves no proxy or robot running."""

from __future__ import annotations

import ctypes
import signal
import subprocess
from pathlib import Path

_PR_SET_PDEATHSIG = 1
_libc = ctypes.CDLL(None, use_errno=True)


def _die_with_parent() -> None:
    _libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def start(argv: list[str], log: Path, env: dict | None = None) -> subprocess.Popen:
    with open(log, "w") as out:
        p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, env=env,
                             preexec_fn=_die_with_parent)
    p.log_path = log
    return p


def stop(p: subprocess.Popen, grace_s: float = 10.0) -> None:
    """SIGTERM, then SIGKILL after GRACE_S."""
    if p.poll() is None:
        p.terminate()
    try:
        p.wait(grace_s)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def tail(p: subprocess.Popen, chars: int = 1500) -> str:
    try:
        return Path(p.log_path).read_text(errors="replace")[-chars:]
    except OSError:
        return ""
