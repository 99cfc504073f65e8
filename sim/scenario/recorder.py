"""Recording an in-process scenario run to MCAP on the simulated clock, so the file is the same
bytes every time (no wall clock in it): log time = a fixed real epoch (schemas/keys.json
recording.sim_log_time_epoch, named in the file's metadata) + the message's stamp_ns, made
strictly increasing so that replay sees the inputs in exactly the order the brain saw them.
Publish times and stamp_ns inside the messages stay simulated time."""

from __future__ import annotations

import json
from datetime import datetime, timezone

from hexwire import schemas
from hexwire.record.mcap_log import McapLog
from hexwire.record.recorder import default_metadata

_UNIX_EPOCH = datetime(1970, 1, 1, tzinfo=timezone.utc)


def sim_log_time_epoch() -> tuple[str, int]:
    """The epoch of simulated runs' log times: (as written in schemas/keys.json, in ns since 1970)."""
    text = schemas.load("keys.json")["recording"]["sim_log_time_epoch"]
    when = datetime.fromisoformat(text.replace("Z", "+00:00"))
    if when.tzinfo is None:
        raise ValueError(f"schemas/keys.json recording.sim_log_time_epoch {text!r}: needs a time zone (Z)")
    delta = when - _UNIX_EPOCH
    return text, (delta.days * 86_400 + delta.seconds) * 10**9 + delta.microseconds * 1_000


class ScenarioRecorder:
    def __init__(self, path: str, robot: str, maze: str, seed: int, params: dict, firmware: str = "host",
                 walls: list | None = None):
        """`walls`: the maze's wall segments (Maze.segments) for the Foxglove scene (record/foxglove.py)."""
        self._file = open(path, "wb")
        epoch, self._epoch_ns = sim_log_time_epoch()
        extra = {"maze": maze, "seed": str(seed), "source": "hexwire scenario",
                 "brain_params": json.dumps(params, sort_keys=True),
                 "log_time_epoch": epoch, "log_time_epoch_ns": str(self._epoch_ns),
                 "log_time": "log_time_epoch + simulated time; publish time and stamp_ns: simulated time"}
        if firmware != "host":  # the host firmware's recordings stay as they were (recordings/ byte for byte)
            extra["firmware"] = firmware
        meta = default_metadata(robot, extra)
        meta.pop("git_revision")  # the same run gives the same file, whatever the checkout
        self._log = McapLog(self._file, meta, walls=walls)
        self._robot = robot
        self._last = -1

    def on_message(self, name: str, msg: dict) -> None:
        entry = schemas.key_table().get(name)
        if entry is None or entry["kind"] != "pubsub":
            return  # e.g. the brain's params_in_force, which is a query answer, not a message
        parts = {"unit": msg["unit"]} if "{unit}" in entry["key"] else {}
        t = max(int(msg.get("stamp_ns", 0)), self._last + 1)  # simulated time
        self._last = t
        self._log.write(schemas.key(name, self._robot, **parts), schemas.canonical_json(msg), self._epoch_ns + t)

    def close(self) -> None:
        self._log.finish()
        self._file.close()
