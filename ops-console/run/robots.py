"""Where each robot of `hexwire run` is in its run: running, out (its simulator ended: the robot
left the maze, or the simulator stopped by itself), restarting (a new run asked from the console's
page), or failed (a new run that did not come up). The stack stays up whatever one robot's run
does; the console shows this (runcontrol.py's status) and offers the new run."""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field

RUNNING, OUT, RESTARTING, FAILED = "running", "out", "restarting", "failed"


@dataclass
class RobotRun:
    robot: str
    state: str = RUNNING
    run: int = 1                      # the how-manieth run of this robot (a new run counts up)
    out_s: float | None = None        # simulated seconds from the run's start to its end
    exited: bool | None = None        # the robot left the maze (else the simulator stopped by itself)
    collisions: int | None = None
    path_m: float | None = None
    why: str = ""                     # what the state rests on, in words
    since: float = field(default_factory=time.monotonic)


class RobotRuns:
    """Every robot's run, shared between the supervisor's main thread and the control socket's."""

    def __init__(self, robots: list[str]):
        self._runs = {r: RobotRun(r) for r in robots}
        self._lock = threading.Lock()

    def __contains__(self, robot: str) -> bool:
        return robot in self._runs

    def state(self, robot: str) -> str:
        with self._lock:
            return self._runs[robot].state

    def out(self, robot: str, summary: dict | None) -> RobotRun:
        """The robot's simulator ended with code 0; its summary (None: none written)."""
        s = summary or {}
        with self._lock:
            r = self._runs[robot]
            r.state, r.since = OUT, time.monotonic()
            r.out_s, r.exited = s.get("sim_time_s"), s.get("exited")
            r.collisions, r.path_m = s.get("collisions"), s.get("path_length_m")
            r.why = "the robot left the maze" if r.exited else "the simulator stopped by itself"
            return RobotRun(**asdict(r))

    def ask_new_run(self, robot: str) -> str | None:
        """Marks the robot restarting; None, or why not."""
        with self._lock:
            r = self._runs.get(robot)
            if r is None:
                return f"no robot {robot!r} in this run (robots: {', '.join(self._runs)})"
            if r.state == RESTARTING:
                return f"{robot} is restarting already"
            r.state, r.why, r.since = RESTARTING, "a new run asked from the console", time.monotonic()
            return None

    def running(self, robot: str) -> None:
        with self._lock:
            r = self._runs[robot]
            r.run += 1
            self._runs[robot] = RobotRun(robot, RUNNING, r.run, why=f"run {r.run}")

    def failed(self, robot: str, why: str) -> None:
        with self._lock:
            r = self._runs[robot]
            r.state, r.why, r.since = FAILED, why, time.monotonic()

    def view(self) -> list[dict]:
        now = time.monotonic()
        with self._lock:
            return [{**{k: v for k, v in asdict(r).items() if k != "since"}, "for_s": round(now - r.since, 1)}
                    for r in self._runs.values()]
