"""`hexwire tune analyse --plot DIR`: step responses and Bode plots of both corridor loops (loop.py)
for the gains in force and the suggested ones, as PNG files.

The curves are python-control's (`step_response` of the closed loop L/(1+L), `frequency_response`
of the open loop L up to the Nyquist frequency); matplotlib draws them on a bare `Figure`, which
renders with Agg and needs no display and no pyplot state."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np
from matplotlib.figure import Figure

from hexwire.ops.tune import loop as tune_loop
from hexwire.ops.tune.model import Model

UNITS = {"offset": ("lateral offset", "m"), "heading": ("heading error", "rad")}
COLOURS = {"current": "tab:blue", "suggested": "tab:orange"}
ZOOM_S = 3.0  # the step plot's upper panel
PHASE_FLOOR_DEG = -450.0  # the Bode phase axis ends here (the -180 deg crossing is what counts)


@dataclass(frozen=True)
class Step:
    t: np.ndarray
    y: np.ndarray        # closed-loop response to a unit step
    stable: bool


@dataclass(frozen=True)
class Bode:
    omega: np.ndarray    # rad/s, up to the Nyquist frequency
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    gain_margin: float
    phase_margin_deg: float
    crossover_radps: float  # where |L| = 1 (nan if it never is)


def _open_loop(gains: dict, model: Model, loop: str):
    return tune_loop.pid_tf(gains, model.sample_time_s) * tune_loop.plant_tf(model, loop)


def step(gains: dict, model: Model, loop: str, horizon_s: float = tune_loop.HORIZON_S) -> Step:
    T = model.sample_time_s
    closed = control.feedback(_open_loop(gains, model, loop), 1)
    stable = bool(np.all(np.abs(closed.poles()) < 1.0))
    t = np.arange(0.0, horizon_s + T / 2, T)
    y = np.asarray(control.step_response(control.ss(closed), timepts=t).outputs).ravel()
    return Step(t, y, stable)


def bode(gains: dict, model: Model, loop: str, points: int = 400) -> Bode:
    T = model.sample_time_s
    L = _open_loop(gains, model, loop)
    omega = np.logspace(math.log10(0.01), math.log10(0.999 * math.pi / T), points)
    response = control.frequency_response(L, omega)
    mag = np.asarray(response.magnitude).ravel()
    phase = np.degrees(np.unwrap(np.asarray(response.phase).ravel()))
    gm, pm = tune_loop._margins(L, "best")
    above = np.nonzero(mag >= 1.0)[0]
    crossover = float(omega[above[-1]]) if above.size and above[-1] + 1 < len(omega) else math.nan
    return Bode(omega, 20 * np.log10(mag), phase, gm, pm, crossover)


def _label(name: str, gains: dict) -> str:
    return f"{name}: kp {gains['kp']:g}, ki {gains['ki']:g}, kd {gains['kd']:g}"


def plot_step(path: Path, loop: str, curves: dict[str, tuple[dict, Step]]) -> None:
    """Two panels: the first ZOOM_S seconds, then the whole horizon (the integral's slow tail)."""
    what, unit = UNITS[loop]
    fig = Figure(figsize=(8, 7), dpi=100)
    zoom_ax, full_ax = fig.subplots(2, 1)
    for ax, until in ((zoom_ax, ZOOM_S), (full_ax, None)):
        for name, (gains, s) in curves.items():
            keep = s.t <= until if until else slice(None)
            y = np.clip(s.y[keep], -2.0, 3.0)  # an unstable loop's growth stays on the page
            ax.plot(s.t[keep], 1.0 - y, color=COLOURS[name],
                    label=_label(name, gains) + ("" if s.stable else " (UNSTABLE)"))
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.axhspan(-0.02, 0.02, color="grey", alpha=0.15, label="2 % band")
        ax.grid(True, alpha=0.3)
        ax.set_ylabel(f"{what} left ({unit} per {unit})")
    zoom_ax.set_title(f"{loop} loop: closed-loop response to a unit {what} (1 - y: what is left of it)")
    zoom_ax.set_xlabel(f"time, s (the first {ZOOM_S:g} s)")
    full_ax.set_xlabel(f"time, s (the whole {tune_loop.HORIZON_S:g} s)")
    zoom_ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, format="png")


def plot_bode(path: Path, loop: str, curves: dict[str, tuple[dict, Bode]]) -> None:
    fig = Figure(figsize=(8, 7), dpi=100)
    mag_ax, phase_ax = fig.subplots(2, 1, sharex=True)
    for name, (gains, b) in curves.items():
        gm = "inf" if not math.isfinite(b.gain_margin) else f"{20 * math.log10(b.gain_margin):.1f} dB"
        pm = "-" if not math.isfinite(b.phase_margin_deg) else f"{b.phase_margin_deg:.0f} deg"
        mag_ax.semilogx(b.omega, b.magnitude_db, color=COLOURS[name], label=f"{_label(name, gains)}; GM {gm}, PM {pm}")
        phase_ax.semilogx(b.omega, b.phase_deg, color=COLOURS[name])
        if math.isfinite(b.crossover_radps):
            mag_ax.axvline(b.crossover_radps, color=COLOURS[name], ls=":", lw=1)
            phase_ax.axvline(b.crossover_radps, color=COLOURS[name], ls=":", lw=1)
    mag_ax.axhline(0.0, color="grey", lw=0.8)
    phase_ax.axhline(-180.0, color="grey", lw=0.8)
    lowest = min(float(np.min(b.phase_deg)) for _, b in curves.values())
    if lowest < PHASE_FLOOR_DEG:  # a long delay winds the phase down by thousands of degrees near Nyquist
        phase_ax.set_ylim(PHASE_FLOOR_DEG, max(0.0, max(float(np.max(b.phase_deg)) for _, b in curves.values())) + 10)
    mag_ax.set_ylabel("|L| dB")
    phase_ax.set_ylabel("phase of L, deg")
    phase_ax.set_xlabel("frequency, rad/s (to the Nyquist frequency; dotted: gain crossover)")
    mag_ax.set_title(f"{loop} loop: open loop L = PID x plant, Bode")
    for ax in (mag_ax, phase_ax):
        ax.grid(True, which="both", alpha=0.3)
    mag_ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, format="png")


def write_plots(out_dir: str, params: dict, suggested: dict[str, dict], model: Model) -> list[Path]:
    """step_<loop>.png and bode_<loop>.png for both loops; the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for loop in tune_loop.LOOPS:
        sets = {"current": params[tune_loop.PID_GROUP[loop]], "suggested": suggested[loop]}
        plot_step(out / f"step_{loop}.png", loop, {n: (g, step(g, model, loop)) for n, g in sets.items()})
        plot_bode(out / f"bode_{loop}.png", loop, {n: (g, bode(g, model, loop)) for n, g in sets.items()})
        written += [out / f"step_{loop}.png", out / f"bode_{loop}.png"]
    return written
