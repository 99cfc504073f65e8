"""Replaying a recording through the brain's pure core: the recorded inputs go in, in recorded
order; the outputs are compared with the recorded ones after canonical JSON, byte for byte."""

from __future__ import annotations

import gc
import json
import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

from hexwire import schemas
from hexwire.brain import core
from hexwire.brain import params as params_mod
from hexwire.record.recording import Record, Recording

INPUTS = set(core.INPUTS)
OUTPUTS = ("cmd_walk", "cmd_obstacle_gait", "brain_decision", "brain_regulation")
SOURCED = frozenset({"cmd_walk", "cmd_obstacle_gait"})  # the console puts them too: only source "brain" is the brain's
PROGRESS_EVERY = 2000


def is_brain_output(r: Record) -> bool:
    if r.name not in OUTPUTS or r.message is None:
        return False
    return r.name not in SOURCED or r.message.get("source") == "brain"


@dataclass(frozen=True)
class Divergence:
    index: int            # position in that key's output sequence
    log_time_ns: int
    key: str
    expected: str | None  # canonical JSON, None when the replay produced more than was recorded
    got: str | None       # canonical JSON, None when the replay produced less


@dataclass
class ReplayResult:
    produced: list[tuple[int, str, dict]] = field(default_factory=list)  # (log time of the input, name, message)
    divergences: list[Divergence] = field(default_factory=list)
    compared: int = 0
    inputs: int = 0

    @property
    def first(self) -> Divergence | None:
        return min(self.divergences, key=lambda d: (d.log_time_ns, d.key)) if self.divergences else None


def initial_params(recording: Recording, override: dict | None) -> dict | None:
    if override is not None:
        return override
    raw = recording.metadata.get("hexwire", {}).get("brain_params")
    try:
        params = json.loads(raw) if raw else None
    except ValueError:
        params = None
    return params_mod.from_older(params) if isinstance(params, dict) else None


def run(recording: Recording, params: dict | None = None,
        progress: Callable[[int, int], None] | None = None) -> ReplayResult:
    """The recording's inputs through the core, its outputs compared byte for byte after canonical
    JSON. A replayed output's canonical JSON is compared with the recorded payload first: when they
    are the same bytes, the recorded message (the payload parsed) has those canonical bytes too
    (canonical JSON parses back to the same message), so they are equal; only when they differ is
    the recorded message made canonical, and that comparison decides, as it always did.

    The cyclic garbage collector is paused meanwhile (the messages make no cycles; its passes over
    the growing list of outputs cost a third of the time), and resumed as it was."""
    paused = gc.isenabled()
    gc.disable()
    try:
        return _run(recording, params, progress)
    finally:
        if paused:
            gc.enable()


def _run(recording: Recording, params: dict | None,
         progress: Callable[[int, int], None] | None) -> ReplayResult:
    robot = recording.robot
    state = core.initial_state(initial_params(recording, params))
    step = core.step
    result = ReplayResult()
    produced = result.produced
    expected: dict[str, list[Record]] = {k: [] for k in OUTPUTS}
    outputs, inputs = frozenset(OUTPUTS), frozenset(INPUTS)
    records = recording.records
    total = len(records)
    n_inputs = 0
    for start in range(0, total, PROGRESS_EVERY):
        if progress:
            progress(start, total)
        for r in records[start:start + PROGRESS_EVERY]:
            name = r.name
            if name in inputs:
                msg = r.message
                if msg is None or (robot and r.robot != robot):
                    continue
                state, out = step(state, ((name, msg),))
                n_inputs += 1
                t = r.log_time_ns
                for o in out:
                    if o[0] in outputs:
                        produced.append((t, o[0], o[1]))
            elif name in outputs:
                if (robot and r.robot != robot) or not is_brain_output(r):
                    continue
                expected[name].append(r)
    result.inputs = n_inputs
    if progress:
        progress(total, total)
    got: dict[str, list[tuple[int, dict]]] = {k: [] for k in OUTPUTS}
    for t, name, msg in produced:
        got[name].append((t, msg))
    canonical = schemas.canonical_json
    for name in OUTPUTS:
        exp, out = expected[name], got[name]
        key = schemas.key(name, robot) if robot else name
        n_exp, n_out = len(exp), len(out)
        for i in range(max(n_exp, n_out)):
            e = exp[i] if i < n_exp else None
            g = out[i] if i < n_out else None
            g_bytes = canonical(g[1]) if g is not None else None
            if e is not None and g_bytes is not None and g_bytes == e.data:
                continue
            e_bytes = canonical(e.message) if e is not None else None
            if e_bytes is not None and g_bytes is not None and e_bytes == g_bytes:
                continue
            t = e.log_time_ns if e is not None else g[0]
            result.divergences.append(Divergence(i, t, key, e_bytes.decode() if e_bytes is not None else None,
                                                 g_bytes.decode() if g_bytes is not None else None))
        result.compared += max(n_exp, n_out)
    return result


def run_legacy(recording: Recording, params: dict | None = None,
               progress: Callable[[int, int], None] | None = None) -> ReplayResult:
    """The replay as it was before it was made fast (bench/bench_replay.py's before figure): every
    recorded and every replayed output through canonical_json, then compared."""
    robot = recording.robot
    state = core.initial_state(initial_params(recording, params))
    result = ReplayResult()
    expected: dict[str, list[tuple[int, bytes]]] = {k: [] for k in OUTPUTS}
    total = len(recording.records)
    for i, r in enumerate(recording.records):
        if progress and i % 2000 == 0:
            progress(i, total)
        if robot and r.robot != robot:
            continue
        if is_brain_output(r):
            expected[r.name].append((r.log_time_ns, schemas.canonical_json(r.message)))
        elif r.name in INPUTS and r.message is not None:
            state, outputs = core.step(state, [(r.name, r.message)])
            result.inputs += 1
            for name, msg in outputs:
                if name in OUTPUTS:
                    result.produced.append((r.log_time_ns, name, msg))
    if progress:
        progress(total, total)
    got: dict[str, list[tuple[int, bytes]]] = {k: [] for k in OUTPUTS}
    for t, name, msg in result.produced:
        got[name].append((t, schemas.canonical_json(msg)))
    for name in OUTPUTS:
        exp, out = expected[name], got[name]
        key = schemas.key(name, robot) if robot else name
        for i in range(max(len(exp), len(out))):
            e = exp[i] if i < len(exp) else None
            g = out[i] if i < len(out) else None
            result.compared += 1
            if e is None or g is None or e[1] != g[1]:
                t = (e or g)[0]
                result.divergences.append(Divergence(i, t, key, e[1].decode() if e else None, g[1].decode() if g else None))
    return result


def metrics(result: ReplayResult) -> dict:
    """Corridor-regulation figures of the replayed outputs."""
    offsets, headings, decisions = [], [], Counter()
    terms: dict[str, list[float]] = {}
    for _, name, msg in result.produced:
        if name == "brain_regulation":
            if msg.get("offset_m") is not None:
                offsets.append(msg["offset_m"])
            if msg.get("heading_rad") is not None:
                headings.append(abs(msg["heading_rad"]))
            for group in ("offset_terms", "heading_terms"):
                for k, v in (msg.get(group) or {}).items():
                    terms.setdefault(f"{group.removesuffix('_terms')}.{k}", []).append(v)
        elif name == "brain_decision":
            decisions[msg["decision"]] += 1
    return {
        "rms_lateral_offset_m": round(math.sqrt(sum(o * o for o in offsets) / len(offsets)), 6) if offsets else None,
        "max_heading_error_rad": round(max(headings), 6) if headings else None,
        "pid_term_ranges": {k: [round(min(v), 6), round(max(v), 6)] for k, v in sorted(terms.items())},
        "decisions": dict(sorted(decisions.items())),
        "regulation_samples": len(offsets),
    }
