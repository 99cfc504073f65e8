"""A model of the corridor regulation loop, identified from what the brain saw and commanded.

While the robot walks a corridor, its lateral offset and heading respond to the walk command:

    offset'  = a * y(t - d_o) + b * heading        (a: m/s per unit y, b: m/s per rad, about the walk speed)
    heading' = c * rotation(t - d_h)               (c: rad/s per unit rotation)

with the commands delayed by whole samples d_o, d_h (the gait takes a step to act, the IR filter
lags). The samples are the brain/regulation messages of the walking phases (x != 0, offset and
heading known), taken in runs of consecutive messages. The IRs are quantised to 1 cm, so the fit
is a least-squares regression of the change over a horizon of H samples on the integrated
inputs over it (one-step differences would be mostly quantisation noise); the delays are the
ones with the best R^2 over 0..max_delay."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from hexwire.jsonfile import read_json_file
from hexwire.record.recording import RecordingError
from hexwire.record.recording import load as load_recording

MIN_SAMPLES = 50          # regulation samples in walking runs below which a fit is refused
GAP_FACTOR = 2.5          # a gap over this many sample times ends a run
DEFAULT_HORIZON_S = 0.5
DEFAULT_MAX_DELAY_S = 0.6


class ModelError(ValueError):
    """A recording or model file that cannot give a model; the message says why."""


@dataclass(frozen=True)
class Sample:
    t_s: float
    offset_m: float
    heading_rad: float
    y: float
    rotation: float


@dataclass(frozen=True)
class LoopFit:
    gains: dict[str, float]   # offset: y_gain_mps, heading_gain_mps; heading: rotation_gain_radps
    delay_samples: int
    r2: float
    rms_residual: float       # over the horizon's change, m or rad
    windows: int


@dataclass(frozen=True)
class Model:
    sample_time_s: float
    offset: LoopFit
    heading: LoopFit
    source: str
    samples: int

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def y_gain(self) -> float:
        return self.offset.gains["y_gain_mps"]

    @property
    def rotation_gain(self) -> float:
        return self.heading.gains["rotation_gain_radps"]


def samples_from_recording(recording) -> list[Sample]:
    """The walking regulation samples of a recording (hexwire.record.recording.Recording)."""
    out = []
    for r in recording.records:
        if r.name != "brain_regulation" or r.message is None:
            continue
        m = r.message
        cmd = m.get("command") or {}
        if cmd.get("x", 0) == 0 or m.get("offset_m") is None or m.get("heading_rad") is None:
            continue
        out.append(Sample(m["stamp_ns"] / 1e9, m["offset_m"], m["heading_rad"], cmd["y"], cmd["rotation"]))
    return out


def _runs(samples: list[Sample]) -> tuple[float, list[list[Sample]]]:
    if len(samples) < 2:
        return 0.0, []
    dts = np.diff([s.t_s for s in samples])
    positive = dts[dts > 0]
    if positive.size == 0:
        return 0.0, []
    # to the microsecond: the stamps' float noise must not tip round(horizon / T) at a half (0.5 s
    # over 0.04 s is 12.5 exactly)
    T = round(float(np.median(positive)), 6)
    runs, current = [], [samples[0]]
    for prev, s in zip(samples, samples[1:]):
        if 0 < s.t_s - prev.t_s <= GAP_FACTOR * T:
            current.append(s)
        else:
            runs.append(current)
            current = [s]
    runs.append(current)
    return T, runs


def _regress(rows: list[list[float]], targets: list[float], names: list[str], delay: int) -> LoopFit | None:
    if len(rows) <= len(names):
        return None
    A, z = np.array(rows), np.array(targets)
    coef, *_ = np.linalg.lstsq(A, z, rcond=None)
    resid = z - A @ coef
    ss_tot = float(np.sum((z - z.mean()) ** 2))
    r2 = 1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else 0.0
    return LoopFit({n: float(c) for n, c in zip(names, coef)}, delay, r2, float(np.sqrt(np.mean(resid ** 2))), len(rows))


def _windows(runs, T: float, H: int, delay: int, loop: str):
    rows, targets = [], []
    for run in runs:
        off = np.array([s.offset_m for s in run])
        hd = np.array([s.heading_rad for s in run])
        y = np.array([s.y for s in run])
        rot = np.array([s.rotation for s in run])
        for k in range(delay, len(run) - H):
            if loop == "offset":
                rows.append([T * y[k - delay:k - delay + H].sum(), T * hd[k:k + H].sum()])
                targets.append(off[k + H] - off[k])
            else:
                rows.append([T * rot[k - delay:k - delay + H].sum()])
                targets.append(hd[k + H] - hd[k])
    return rows, targets


def fit(samples: list[Sample], source: str = "samples", horizon_s: float = DEFAULT_HORIZON_S,
        max_delay_s: float = DEFAULT_MAX_DELAY_S) -> Model:
    """Least-squares fit of the model; ModelError when there is not enough to fit."""
    T, runs = _runs(samples)
    usable = sum(len(r) for r in runs)
    if usable < MIN_SAMPLES or T <= 0:
        raise ModelError(f"{source}: {usable} walking regulation samples (brain/regulation with x != 0 and a "
                         f"known offset and heading); a fit needs at least {MIN_SAMPLES}")
    H = max(1, round(horizon_s / T))
    fits = {}
    for loop, names in (("offset", ["y_gain_mps", "heading_gain_mps"]), ("heading", ["rotation_gain_radps"])):
        best = None
        for delay in range(0, max(0, round(max_delay_s / T)) + 1):
            f = _regress(*_windows(runs, T, H, delay, loop), names, delay)
            if f is not None and (best is None or f.r2 > best.r2 + 1e-12):
                best = f
        if best is None:
            raise ModelError(f"{source}: the walking runs are too short for a {horizon_s} s horizon "
                             f"({H} samples of {T:.4f} s)")
        fits[loop] = best
    model = Model(T, fits["offset"], fits["heading"], source, usable)
    for name, gain in (("offset y_gain_mps", model.y_gain), ("heading rotation_gain_radps", model.rotation_gain)):
        if not gain > 0:
            raise ModelError(f"{source}: fitted {name} is {gain:.4g}, not positive: the commands do not "
                             f"explain the motion (too little excitation in the recording?)")
    return model


def fit_recording(path: str, progress=None, **kw) -> Model:
    """progress: as hexwire.record.recording.load's, for reading the file"""
    return fit_recordings([path], progress, **kw)


def fit_recordings(paths: list[str], progress=None, **kw) -> Model:
    """One fit over the walking runs of several recordings (each file's runs kept apart: their
    clocks may overlap). A single straight corridor may hold too little excitation for a fit (the
    regulator keeps the robot centred); the goldens together hold turns, a crossing and a maze.
    progress: as hexwire.record.recording.load's, for reading each file."""
    samples: list[Sample] = []
    for path in paths:
        try:
            recording = load_recording(path, progress)
        except RecordingError as exc:
            raise ModelError(str(exc)) from None
        got = samples_from_recording(recording)
        if samples and got:  # start this file's runs well after the last one's end
            shift = samples[-1].t_s - got[0].t_s + 3600.0
            got = [replace(g, t_s=g.t_s + shift) for g in got]
        samples += got
    return fit(samples, source=", ".join(paths), **kw)


def save(model: Model, path: str) -> None:
    Path(path).write_text(json.dumps(model.as_dict(), indent=2) + "\n", encoding="utf-8")


def _loop_from(d: dict, loop: str, names: tuple[str, ...], where: str) -> LoopFit:
    part = d.get(loop)
    if not isinstance(part, dict) or not isinstance(part.get("gains"), dict):
        raise ModelError(f"{where}: '{loop}.gains' is missing")
    gains = {}
    for n in names:
        v = part["gains"].get(n)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ModelError(f"{where}: '{loop}.gains.{n}' must be a finite number, not {v!r}")
        gains[n] = float(v)
    delay = part.get("delay_samples", 0)
    if not isinstance(delay, int) or isinstance(delay, bool) or not 0 <= delay <= 100:
        raise ModelError(f"{where}: '{loop}.delay_samples' must be an integer 0..100, not {delay!r}")
    return LoopFit(gains, delay, float(part.get("r2", math.nan)), float(part.get("rms_residual", math.nan)),
                   int(part.get("windows", 0)))


def load(path: str) -> Model:
    """A model file written by `hexwire tune model FILE --out MODEL`."""
    d = read_json_file(path, "model file", ModelError)
    where = f"model file {path}"
    if not isinstance(d, dict):
        raise ModelError(f"{where}: must be a JSON object")
    T = d.get("sample_time_s")
    if not isinstance(T, (int, float)) or isinstance(T, bool) or not 0 < T < 10:
        raise ModelError(f"{where}: 'sample_time_s' must be a number of seconds in (0, 10), not {T!r}")
    model = Model(float(T), _loop_from(d, "offset", ("y_gain_mps", "heading_gain_mps"), where),
                  _loop_from(d, "heading", ("rotation_gain_radps",), where), str(d.get("source", path)),
                  int(d.get("samples", 0)))
    for name, gain in (("offset.gains.y_gain_mps", model.y_gain), ("heading.gains.rotation_gain_radps", model.rotation_gain)):
        if gain <= 0:
            raise ModelError(f"{where}: '{name}' must be positive, not {gain}")
    return model
