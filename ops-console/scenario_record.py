"""Recording an in-process scenario run to MCAP on the simulated clock, so the file is the same
bytes every time (no wall clock in it): log time = the message's stamp_ns, made strictly
increasing so that replay sees the inputs in exactly the order the brain saw them."""

from __future__ import annotations

import json

from hexwire import schemas

from .mcap_log import McapLog
from .record import default_metadata


class ScenarioRecorder:
    def __init__(self, path: str, robot: str, maze: str, seed: int, params: dict, firmware: str = "host"):
        self._file = open(path, "wb")
        extra = {"maze": maze, "seed": str(seed), "source": "hexwire scenario",
                 "brain_params": json.dumps(params, sort_keys=True)}
        if firmware != "host":  # the host firmware's recordings stay as they were (recordings/ byte for byte)
            extra["firmware"] = firmware
        meta = default_metadata(robot, extra)
        meta.pop("git_revision")  # the same run gives the same file, whatever the checkout
        self._log = McapLog(self._file, meta)
        self._robot = robot
        self._last = -1

    def on_message(self, name: str, msg: dict) -> None:
        entry = schemas.key_table().get(name)
        if entry is None or entry["kind"] != "pubsub":
            return  # e.g. the brain's params_in_force, which is a query answer, not a message
        parts = {"unit": msg["unit"]} if "{unit}" in entry["key"] else {}
        t = max(int(msg.get("stamp_ns", 0)), self._last + 1)
        self._last = t
        self._log.write(schemas.key(name, self._robot, **parts), schemas.canonical_json(msg), t)

    def close(self) -> None:
        self._log.finish()
        self._file.close()
