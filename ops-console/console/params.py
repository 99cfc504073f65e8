"""The parameters page's server side: the fields of the brain's parameter schema with their ranges
(for the page's editor), a page's change checked against that schema before it is sent to the
brain's queryable hex/<r>/params/brain, and the gains' step response from `hexwire tune analyse`
with the limits of `hexwire tune suggest` each loop misses (tune/loop.py Target: defined there only).

The analysis runs `hexwire tune analyse --json` as a subprocess, not in this process: tune is a
layer above the console (tests/test_import_direction.py), it brings python-control and reads a
recording to fit its model, and a subprocess keeps all that (seconds of work, a heavy import, a
possible crash) out of the console's server, bounded by a timeout. The figures are cached per set
of gains, so the page asking again costs nothing."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
import threading

from hexwire import schemas
from hexwire.brain.params import GROUPS, SCHEMA

log = logging.getLogger("hexwire.ops")

ANALYSE_TIMEOUT_S = 60.0
ANALYSIS_KEYS = ("offset", "heading", "target")   # of `hexwire tune analyse --json`
PID_GROUPS = ("offset_pid", "heading_pid")        # the gains the analysis is of
SET_BY_SERVER = ("stamp_ns", "seq")


class ParamsError(ValueError):
    """A parameter change from the page that the console refuses before sending it; says why."""


def params_fields() -> list[dict]:
    """Every field of every group: name, type, bounds (None where the schema has none), description."""
    props = schemas.load(f"zenoh/{SCHEMA}.schema.json")["properties"]
    out = []
    for group in GROUPS:
        for field, spec in props[group]["properties"].items():
            out.append({"group": group, "field": field, "type": spec["type"],
                        "minimum": spec.get("minimum"), "exclusive_minimum": spec.get("exclusiveMinimum"),
                        "maximum": spec.get("maximum"), "exclusive_maximum": spec.get("exclusiveMaximum"),
                        "description": spec.get("description", "")})
    return out


def build_change(request: dict, seq: int, stamp_ns: int) -> dict:
    """A page's {"change": {group: {field: value, ...}, ...}} -> a params_brain payload, validated
    against the schema (ranges, types, known groups and fields). Raises ParamsError."""
    extra = sorted(set(request) - {"change"})
    if extra:
        raise ParamsError(f"params: field '{extra[0]}': is not part of a parameter change (send {{\"change\": ...}})")
    change = request.get("change")
    if not isinstance(change, dict):
        raise ParamsError(f"params: field 'change': must be an object of groups ({', '.join(GROUPS)}), "
                          f"not {type(change).__name__}")
    for f in SET_BY_SERVER:
        if f in change:
            raise ParamsError(f"params: field '{f}': is set by the console server, not by the page")
    if not change or not any(isinstance(v, dict) and v for v in change.values()):
        raise ParamsError("params: the change is empty: nothing to apply")
    try:
        return schemas.validate(SCHEMA, {"stamp_ns": stamp_ns, "seq": seq, **change})
    except schemas.MessageError as exc:
        raise ParamsError(str(exc)) from None


def gains_of(params: dict) -> dict:
    """The PID groups of a params_brain payload: what the analysis depends on."""
    return {g: params[g] for g in PID_GROUPS}


class ParamsAnalysis:
    """`hexwire tune analyse --json --params FILE` with the parameters in force; cached per gains."""

    def __init__(self, argv: list[str] | None = None, timeout_s: float = ANALYSE_TIMEOUT_S):
        self.argv = argv or [sys.executable, "-m", "hexwire.cli", "tune", "analyse", "--json"]
        self.timeout_s = timeout_s
        self._cache: dict[str, dict] = {}
        self._lock = threading.Lock()   # one analysis at a time: it takes seconds of a core

    def figures(self, params: dict) -> tuple[bool, dict | str]:
        """(True, {"offset": {..., "misses": {...}}, "heading": {...}, "target": {...}}) or (False,
        why there are none). "misses": figure -> the limit of the target the loop misses, said by tune."""
        gains = json.dumps(gains_of(params), sort_keys=True)
        with self._lock:
            if gains in self._cache:
                return True, self._cache[gains]
            ok, out = self._run(params)
            if ok:
                self._cache[gains] = out
            return ok, out

    def _run(self, params: dict) -> tuple[bool, dict | str]:
        with tempfile.TemporaryDirectory(prefix="hexwire-console-") as tmp:
            path = os.path.join(tmp, "params.json")
            with open(path, "wb") as f:
                f.write(schemas.canonical_json(params))
            try:
                done = subprocess.run([*self.argv, "--params", path], capture_output=True, text=True,
                                      timeout=self.timeout_s, stdin=subprocess.DEVNULL)
            except subprocess.TimeoutExpired:
                return False, f"hexwire tune analyse took longer than {self.timeout_s:g} s"
            except OSError as exc:
                return False, f"cannot run hexwire tune analyse: {exc}"
        # exit 1 is "a loop is unstable": the figures are still printed and say so
        try:
            figures = json.loads(done.stdout) if done.returncode in (0, 1) else None
        except ValueError:
            figures = None
        if not isinstance(figures, dict) or not set(ANALYSIS_KEYS) <= set(figures):
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
            log.warning("hexwire tune analyse failed (exit %d): %s", done.returncode, tail[0])
            return False, f"hexwire tune analyse failed (exit {done.returncode}): {tail[0][:300]}"
        return True, {k: figures[k] for k in ANALYSIS_KEYS}
