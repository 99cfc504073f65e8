"""The corridor regulation loops in python-control: the brain's discrete PID around the model.

Each loop is analysed on its own: heading -> rotation does not depend on the offset, and the
offset loop sees the heading only as a disturbance, so the pair is stable exactly when both loops
are. At the sample time T of the model, brain/pid.py is, for e = -measurement:

    C(z) = kp + ki*T*z/(z-1) + (alpha*kd/T) * (z-1)/(z-(1-alpha)),   alpha = T/(d_filter_s + T)

(forward-Euler integral used in the same step, derivative on the measurement, which equals the
derivative of the error since the setpoint is zero). The plant of a loop is g*T/(z-1) * z^-d.
The step response is that of the closed loop L/(1+L): how a unit offset (or heading error) is
taken out, 1 - response being what is left of it. Saturation and anti-windup are not in the
linear model: keep the gains where the outputs stay inside out_limit for the errors you expect."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import control
import numpy as np

from hexwire.ops.tune.model import Model

LOOPS = ("offset", "heading")
PID_GROUP = {"offset": "offset_pid", "heading": "heading_pid"}
HORIZON_S = 20.0


def pid_tf(gains: dict, T: float) -> control.TransferFunction:
    alpha = T / (gains["d_filter_s"] + T)
    p = control.tf([gains["kp"]], [1], T)
    i = control.tf([gains["ki"] * T, 0], [1, -1], T)
    d = control.tf([alpha * gains["kd"] / T, -alpha * gains["kd"] / T], [1, -(1 - alpha)], T)
    return p + i + d


def plant_tf(model: Model, loop: str) -> control.TransferFunction:
    T = model.sample_time_s
    fit = model.offset if loop == "offset" else model.heading
    gain = model.y_gain if loop == "offset" else model.rotation_gain
    den = np.polymul([1.0, -1.0], [1.0] + [0.0] * fit.delay_samples)
    return control.tf([gain * T], den, T)


@dataclass(frozen=True)
class LoopFigures:
    stable: bool
    rise_time_s: float | None
    overshoot_pct: float | None
    settling_time_s: float | None
    steady_state_error: float | None
    gain_margin: float | None       # factor (inf when the phase never crosses -180 deg)
    phase_margin_deg: float | None
    max_pole_radius: float

    def as_dict(self) -> dict:
        def clean(v):
            return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else round(v, 6)
        return {"stable": self.stable, "rise_time_s": clean(self.rise_time_s), "overshoot_pct": clean(self.overshoot_pct),
                "settling_time_s": clean(self.settling_time_s), "steady_state_error": clean(self.steady_state_error),
                "gain_margin": clean(self.gain_margin), "gain_margin_db": clean(20 * math.log10(self.gain_margin))
                if self.gain_margin and math.isfinite(self.gain_margin) and self.gain_margin > 0 else None,
                "phase_margin_deg": clean(self.phase_margin_deg), "max_pole_radius": round(self.max_pole_radius, 6)}


def _margins(L, method: str) -> tuple[float, float]:
    with warnings.catch_warnings():
        # 'best' says when it falls back to 'frd'; that is its job, not news for the operator
        warnings.simplefilter("ignore")
        try:
            gm, pm, *_ = control.stability_margins(L, method=method)
        except ValueError:
            # 'best' refines the polynomial answer on a spline of the frequency response, and
            # scipy's spline fit refuses some responses ("Invalid inputs"): the polynomial one
            if method == "poly":
                raise
            gm, pm, *_ = control.stability_margins(L, method="poly")
    return float(gm), float(pm)


def analyse_loop(gains: dict, model: Model, loop: str, margins: str = "best",
                 max_overshoot_pct: float | None = None) -> LoopFigures:
    """Figures of one loop. `margins`: stability_margins' method ('poly' is faster, 'best' checks
    it); with `max_overshoot_pct`, a stable loop over it is returned without its margins (a
    search skips it anyway)."""
    T = model.sample_time_s
    L = pid_tf(gains, T) * plant_tf(model, loop)
    closed = control.feedback(L, 1)
    poles = closed.poles()
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    if radius >= 1.0:
        return LoopFigures(False, None, None, None, None, *_margins(L, margins), radius)
    t = np.arange(0.0, HORIZON_S + T / 2, T)
    y = np.asarray(control.step_response(control.ss(closed), timepts=t).outputs).ravel()
    info = control.step_info(y, t, final_output=1.0)
    overshoot = float(info["Overshoot"])
    gm, pm = (math.nan, math.nan) if max_overshoot_pct is not None and overshoot > max_overshoot_pct \
        else _margins(L, margins)
    settling = float(info["SettlingTime"])
    return LoopFigures(True, float(info["RiseTime"]), overshoot, settling if math.isfinite(settling) else None,
                       float(1.0 - y[-1]), gm, pm, radius)


def analyse(params: dict, model: Model) -> dict[str, LoopFigures]:
    return {loop: analyse_loop(params[PID_GROUP[loop]], model, loop) for loop in LOOPS}


@dataclass(frozen=True)
class Target:
    """The limits a loop's figures must meet: what `hexwire tune suggest` searches for by default,
    and what the console's parameter page warns about for the gains in force."""
    max_overshoot_pct: float = 10.0
    min_phase_margin_deg: float = 30.0
    min_gain_margin: float = 2.0

    def misses(self, f: LoopFigures) -> dict[str, str]:
        """Each limit the figures miss: the figure's name (a LoopFigures field) -> the miss said with
        the figure and the limit ("overshoot 53.4 % > 10 %"); empty when they meet all. A margin
        that does not exist (the phase never crosses -180 deg, the gain never 1) is not a miss; a
        search's figures without margins (analyse_loop's max_overshoot_pct) miss on the overshoot."""
        if not f.stable:
            return {"stable": f"unstable (closed-loop pole at radius {f.max_pole_radius:.3f} >= 1)"}
        out = {}
        if f.overshoot_pct is None or not f.overshoot_pct <= self.max_overshoot_pct:
            out["overshoot_pct"] = f"overshoot {_num(f.overshoot_pct, 1)} % > {self.max_overshoot_pct:g} %"
        if f.settling_time_s is None or not f.settling_time_s < HORIZON_S:
            out["settling_time_s"] = f"does not settle within {HORIZON_S:g} s"
        if f.phase_margin_deg is not None and math.isfinite(f.phase_margin_deg) \
                and f.phase_margin_deg < self.min_phase_margin_deg:
            out["phase_margin_deg"] = f"phase margin {f.phase_margin_deg:.1f} deg < {self.min_phase_margin_deg:g} deg"
        if f.gain_margin is not None and math.isfinite(f.gain_margin) and f.gain_margin < self.min_gain_margin:
            out["gain_margin"] = (f"gain margin {f.gain_margin:.2f} ({_db(f.gain_margin)}) < {self.min_gain_margin:g} "
                                  f"({_db(self.min_gain_margin)})")
        return out

    def meets(self, f: LoopFigures) -> bool:
        return not self.misses(f)

    def as_dict(self) -> dict:
        return {"max_overshoot_pct": self.max_overshoot_pct, "min_phase_margin_deg": self.min_phase_margin_deg,
                "min_gain_margin": self.min_gain_margin}


def _num(v: float | None, digits: int) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def _db(factor: float) -> str:
    return f"{20 * math.log10(factor):.1f} dB" if factor > 0 else "-inf dB"


def report(figures: dict[str, LoopFigures], target: Target) -> dict:
    """`hexwire tune analyse --json`: each loop's figures with the limits of the target it misses
    ("misses", empty when it meets them all), and the target."""
    return {**{loop: {**f.as_dict(), "misses": target.misses(f)} for loop, f in figures.items()},
            "target": target.as_dict()}


KP_FACTORS = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0)
KD_FACTORS = (0.0, 0.5, 1.0, 2.0)
KI_FACTORS = (0.5, 1.0, 2.0)


def suggest_loop(gains: dict, model: Model, loop: str, target: Target) -> tuple[dict, LoopFigures, int]:
    """The fastest-settling gains of a fixed grid around the current ones (kp x kd x ki factors)
    that meet the target; ties go to the smaller gains. Returns (gains, figures, candidates
    tried); the current gains when none of the grid meets the target."""
    best_key, best = None, (dict(gains), analyse_loop(gains, model, loop))
    tried = 0
    for fp in KP_FACTORS:
        for fd in KD_FACTORS:
            for fi in KI_FACTORS:
                cand = dict(gains, kp=round(gains["kp"] * fp, 4), kd=round(gains["kd"] * fd, 4), ki=round(gains["ki"] * fi, 4))
                f = analyse_loop(cand, model, loop, margins="poly", max_overshoot_pct=target.max_overshoot_pct)
                tried += 1
                if not target.meets(f):
                    continue
                key = (round(f.settling_time_s, 6), cand["kp"] + cand["kd"] + cand["ki"])
                if best_key is None or key < best_key:
                    best_key, best = key, (cand, f)
    if best_key is not None:
        best = (best[0], analyse_loop(best[0], model, loop))
    return best[0], best[1], tried


def fragment(params: dict, suggested: dict[str, dict]) -> dict:
    """A partial params_brain payload holding the suggested PID gains."""
    out = {"stamp_ns": 0, "seq": 0}
    for loop in LOOPS:
        g = suggested[loop]
        out[PID_GROUP[loop]] = {k: g[k] for k in ("kp", "ki", "kd")}
    return out
