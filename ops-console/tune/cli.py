"""`hexwire tune model|analyse|suggest`: the corridor PID tuned on a model identified from a recording."""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import math
import os
import sys
import time

from hexwire import payload as hexwire_payload
from hexwire import progress, schemas
from hexwire.brain import params as brain_params
from hexwire.brain import replay
from hexwire.ops.tune import loop as tune_loop
from hexwire.ops.tune import model as tune_model
from hexwire.ops.tune import plot as tune_plot
from hexwire.ops.tune.model import ModelError
from hexwire.record.recording import RecordingError, load
from hexwire.usage import fail
from hexwire.zsession import open_session, timed_out

COMMAND = "tune"


def default_recordings() -> list[str]:
    """The golden recordings (recordings/*.mcap): fitted together, a straight corridor's little
    excitation is not the whole model."""
    return [str(p) for p in sorted((schemas.schemas_dir().parent / "recordings").glob("*.mcap"))]


def _fmt(v, unit: str = "", digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}{unit}"


def print_model(m: tune_model.Model) -> None:
    print(f"model from {m.source}: {m.samples} walking regulation samples, sample time {m.sample_time_s * 1000:.1f} ms")
    o, h = m.offset, m.heading
    print(f"  offset'  = {o.gains['y_gain_mps']:.4f} m/s * y(t - {o.delay_samples * m.sample_time_s:.2f} s)"
          f" {o.gains['heading_gain_mps']:+.4f} m/s * heading    R^2 {o.r2:.3f}, RMS residual {o.rms_residual * 1000:.2f} mm"
          f" ({o.windows} windows)")
    print(f"  heading' = {h.gains['rotation_gain_radps']:.4f} rad/s * rotation(t - {h.delay_samples * m.sample_time_s:.2f} s)"
          f"                R^2 {h.r2:.3f}, RMS residual {h.rms_residual:.4f} rad ({h.windows} windows)")


def print_figures(title: str, figures: dict[str, tune_loop.LoopFigures]) -> None:
    print(title)
    print(f"  {'loop':8} {'stable':6} {'rise':>8} {'overshoot':>10} {'settling':>9} {'ss error':>9} {'gain margin':>16} {'phase margin':>12}")
    for loop, f in figures.items():
        d = f.as_dict()
        gm = "inf" if f.gain_margin == float("inf") else (f"{d['gain_margin']:.2f} ({d['gain_margin_db']:.1f} dB)"
                                                          if d["gain_margin_db"] is not None else _fmt(d["gain_margin"], "", 2))
        settling = _fmt(d["settling_time_s"], " s", 2) if f.stable and d["settling_time_s"] is not None else \
            (f"> {tune_loop.HORIZON_S:.0f} s" if f.stable else "-")
        print(f"  {loop:8} {'yes' if f.stable else 'NO':6} {_fmt(d['rise_time_s'], ' s', 2):>8} "
              f"{_fmt(d['overshoot_pct'], ' %', 1):>10} {settling:>9} {_fmt(d['steady_state_error'], '', 4):>9} "
              f"{gm:>16} {_fmt(d['phase_margin_deg'], ' deg', 1):>12}")
        if not f.stable:
            print(f"           closed-loop pole at radius {f.max_pole_radius:.4f} (>= 1): unstable")


def print_misses(figures: dict[str, tune_loop.LoopFigures], target: tune_loop.Target) -> None:
    print(f"against the limits of `hexwire tune suggest` ({describe(target)}):")
    for loop, f in figures.items():
        missed = target.misses(f)
        print(f"  {loop} loop: " + ("meets them" if not missed else "MISSES " + "; ".join(missed.values())))


def describe(target: tune_loop.Target) -> str:
    return (f"overshoot <= {target.max_overshoot_pct:g} %, phase margin >= {target.min_phase_margin_deg:g} deg, "
            f"gain margin >= {target.min_gain_margin:g}")


def _params(args):
    try:
        return brain_params.load(args.params)
    except brain_params.ParamError as exc:
        raise ModelError(f"--params: {exc}") from None


def _fit(paths: list[str], **kw) -> tune_model.Model:
    if not paths:
        raise ModelError("no recordings to fit the model to (recordings/*.mcap is empty: give --from-recording FILE)")
    with progress.bar(f"reading {', '.join(os.path.basename(p) for p in paths)}", " msg") as b:
        return tune_model.fit_recordings(paths, progress.tracker(b), **kw)


def _model(args) -> tune_model.Model:
    if args.model and args.from_recording:
        raise ModelError("give --model or --from-recording, not both")
    if args.model:
        return tune_model.load(args.model)
    return _fit(args.from_recording or default_recordings())


def run_model(args) -> int:
    if not args.horizon > 0 or not args.max_delay >= 0:
        return fail(COMMAND, f"--horizon must be > 0 and --max-delay >= 0 (got {args.horizon}, {args.max_delay})")
    try:
        m = _fit(args.file, horizon_s=args.horizon, max_delay_s=args.max_delay)
    except ModelError as exc:
        return fail(COMMAND, str(exc))
    print_model(m)
    if args.out:
        tune_model.save(m, args.out)
        print(f"wrote {args.out}")
    return 0


def run_analyse(args) -> int:
    try:
        params, model = _params(args), _model(args)
    except ModelError as exc:
        return fail(COMMAND, str(exc))
    if args.plot:  # a folder that cannot be made is said before the search for the suggested gains (seconds)
        try:
            os.makedirs(args.plot, exist_ok=True)
        except OSError as exc:
            return fail(COMMAND, f"--plot {args.plot}: {exc.strerror or exc}")
    figures = tune_loop.analyse(params, model)
    # with --json standard output holds the one JSON document; the table goes to stderr
    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
        print_model(model)
        print_figures(f"closed loops with the gains of {args.params or 'brain/params.json'}:", figures)
        print_misses(figures, tune_loop.Target())
    if args.plot:
        target = tune_loop.Target()
        suggested = {loop: tune_loop.suggest_loop(params[tune_loop.PID_GROUP[loop]], model, loop, target)[0]
                     for loop in tune_loop.LOOPS}
        try:
            written = tune_plot.write_plots(args.plot, params, suggested, model)
        except OSError as exc:
            return fail(COMMAND, f"--plot {args.plot}: {exc.strerror or exc}")
        with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
            print(f"plots of the current and the suggested gains (`hexwire tune suggest`'s default target): "
                  f"{', '.join(str(p) for p in written)}")
    if args.json:
        print(json.dumps(tune_loop.report(figures, tune_loop.Target()), indent=2))
    return 0 if all(f.stable for f in figures.values()) else 1


def _replay_recording(path: str):
    try:
        with progress.bar(f"reading {os.path.basename(path)}", " msg") as b:
            recording = load(path, progress.tracker(b))
    except RecordingError as exc:
        raise ModelError(f"--check-replay: {exc}") from None
    if not recording.robot:
        raise ModelError(f"--check-replay {path}: no hexwire messages in it")
    return recording


def _check_replay(recording, params: dict, suggested: dict) -> None:
    path = recording.path
    base = replay.initial_params(recording, None) or params
    new = copy.deepcopy(base)
    for loop in tune_loop.LOOPS:
        new[tune_loop.PID_GROUP[loop]].update({k: suggested[loop][k] for k in ("kp", "ki", "kd")})
    current, tuned = replay.metrics(replay.run(recording, base)), replay.metrics(replay.run(recording, new))
    print(f"replay of {path} (open loop: the recorded sensor inputs, so the offsets are the recorded ones; "
          f"the PID terms and commands are the new gains'):")
    print(f"  {'figure':28} {'current':>22} {'suggested':>22}")
    for key in ("rms_lateral_offset_m", "max_heading_error_rad", "regulation_samples"):
        print(f"  {key:28} {str(current[key]):>22} {str(tuned[key]):>22}")
    for key in sorted(set(current["pid_term_ranges"]) | set(tuned["pid_term_ranges"])):
        print(f"  {key:28} {str(current['pid_term_ranges'].get(key)):>22} {str(tuned['pid_term_ranges'].get(key)):>22}")
    print(f"  {'decisions':28} {json.dumps(current['decisions'])} -> {json.dumps(tuned['decisions'])}")


def apply(change: dict, robot: str, config: str | None, timeout_s: float = 5.0) -> tuple[bool, str]:
    """Send the change as a query on hex/<robot>/params/brain: (accepted, the brain's answer)."""
    key = schemas.key("params_brain", robot)
    session = open_session(config)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:   # a fresh session takes a moment to meet the brain
            for reply in session.get(key, payload=json.dumps(change), timeout=min(2.0, timeout_s)):
                if reply.ok is not None:
                    try:  # what answered may not be our brain: its answer is read like any payload
                        answer = hexwire_payload.decode("params_brain", reply.ok.payload.to_bytes())
                    except schemas.MessageError as exc:
                        return False, f"the answer on {key} was refused: {exc}"
                    return True, schemas.canonical_json(answer).decode()
                if timed_out(reply):  # zenoh's own word for no answer within the get's timeout: ask again
                    break
                return False, reply.err.payload.to_bytes()[:1000].decode("utf-8", "replace")
            time.sleep(0.1)
        return False, f"no brain answered on {key} within {timeout_s:.0f} s"
    finally:
        session.close()


def run_suggest(args) -> int:
    if not 0 <= args.max_overshoot <= 100 or not 0 <= args.min_phase_margin < 90 or not args.min_gain_margin >= 1:
        return fail(COMMAND, "--max-overshoot must be 0..100 %, --min-phase-margin 0..90 deg, --min-gain-margin >= 1")
    try:
        params, model = _params(args), _model(args)
        recording = _replay_recording(args.check_replay) if args.check_replay else None
    except ModelError as exc:
        return fail(COMMAND, str(exc))
    target = tune_loop.Target(args.max_overshoot, args.min_phase_margin, args.min_gain_margin)
    print_model(model)
    current = tune_loop.analyse(params, model)
    suggested, figures, found = {}, {}, {}
    for loop in tune_loop.LOOPS:
        g, f, tried = tune_loop.suggest_loop(params[tune_loop.PID_GROUP[loop]], model, loop, target)
        suggested[loop], figures[loop] = g, f
        found[loop] = target.meets(f)
        print(f"{loop}: {tried} candidates; " + ("best meeting the target" if found[loop] else
                                                  "none meets the target, keeping the current gains"))
    print_figures("current gains:", current)
    print_figures(f"suggested ({describe(target)}, fastest settling):", figures)
    change = tune_loop.fragment(params, suggested)
    text = json.dumps(change, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    if recording is not None:
        _check_replay(recording, params, suggested)
    if args.apply:
        change["stamp_ns"] = time.time_ns()
        ok, answer = apply(change, args.robot, args.zenoh_config)
        if ok:
            print(f"applied on {schemas.key('params_brain', args.robot)}; in force: {answer}")
        else:
            print(f"refused by the brain on {schemas.key('params_brain', args.robot)}: {answer}")
            return 1
    return 0


def _model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE", help="brain parameters (default brain/params.json)")
    p.add_argument("--model", metavar="FILE", help="a model file from `hexwire tune model FILE --out MODEL`")
    p.add_argument("--from-recording", metavar="FILE", nargs="+",
                   help="fit the model to these recordings together (default: the goldens, recordings/*.mcap)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(COMMAND, help="identify the corridor loop, analyse and tune the brain's PID (python-control)",
        description="Fits the corridor model to a recording's regulation messages (model), gives both closed loops' step responses and margins with python-control (analyse), and searches gains that meet limits (suggest).")
    tsub = p.add_subparsers(dest="tune_command", required=True, metavar="STEP")

    m = tsub.add_parser("model", help="fit the corridor model to a recording's brain/regulation messages",
        description="Fits offset and heading rates with command delays to a recording's walking brain/regulation samples; prints the model and its fit, or writes it with --out.")
    m.add_argument("file", nargs="+", help="MCAP recordings, fitted together")
    m.add_argument("--horizon", metavar="S", type=float, default=tune_model.DEFAULT_HORIZON_S, help="regression horizon, s")
    m.add_argument("--max-delay", metavar="S", type=float, default=tune_model.DEFAULT_MAX_DELAY_S, help="longest command delay tried, s")
    m.add_argument("--out", metavar="FILE", help="write the model as JSON to this file")
    m.set_defaults(run=run_model)

    a = tsub.add_parser("analyse", help="step response and margins of both loops; exit 1 if one is unstable",
        description="Closes both corridor loops with the brain's gains on the model: rise, overshoot, settling, steady-state error, gain and phase margins, and the limits of `suggest` each loop misses; exit 1 if a loop is unstable. --json prints only the figures (with each loop's misses and the target), as one JSON document.")
    _model_args(a)
    a.add_argument("--json", action="store_true", help="also print the figures as JSON")
    a.add_argument("--plot", metavar="DIR", help="write step_<loop>.png and bode_<loop>.png of both loops, for the "
                   "current gains and those `hexwire tune suggest` finds with its default target")
    a.set_defaults(run=run_analyse)

    s = tsub.add_parser("suggest", help="search PID gains on the model and print them as a params fragment",
        description="Searches PID gains on the model for the fastest loops within the overshoot and margin limits; prints them as a brain params fragment (--out writes it, --apply puts it to the running brain).")
    _model_args(s)
    target = tune_loop.Target()   # the one definition of the limits: the console warns against the same
    s.add_argument("--max-overshoot", metavar="PERCENT", type=float, default=target.max_overshoot_pct,
                   help=f"percent (default {target.max_overshoot_pct:g})")
    s.add_argument("--min-phase-margin", metavar="DEG", type=float, default=target.min_phase_margin_deg,
                   help=f"degrees (default {target.min_phase_margin_deg:g})")
    s.add_argument("--min-gain-margin", metavar="FACTOR", type=float, default=target.min_gain_margin,
                   help=f"factor (default {target.min_gain_margin:g}, {20 * math.log10(target.min_gain_margin):.0f} dB)")
    s.add_argument("--out", metavar="FILE", help="write the params fragment to this file")
    s.add_argument("--apply", action="store_true", help="put the gains live on hex/<robot>/params/brain")
    s.add_argument("--robot", metavar="ID", default="hex1", help="robot id for --apply (default hex1)")
    s.add_argument("--zenoh-config", metavar="FILE", help="zenoh config file for --apply")
    s.add_argument("--check-replay", metavar="FILE", help="replay this recording with current and suggested gains")
    s.set_defaults(run=run_suggest)
