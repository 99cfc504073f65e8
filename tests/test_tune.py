"""`hexwire tune`: the model fit against data made with python-control, the closed-loop analysis,
the deterministic gain search, --apply against a real brain node on a private hub, bad input."""

import copy
import json
import threading
from pathlib import Path

import control
import numpy as np
import pytest

from hexwire import schemas
from hexwire.brain import initial_state, params as brain_params
from hexwire.brain.node import BrainNode
from hexwire.cli import main
from hexwire.ops.tune import cli as tune
from hexwire.ops.tune import loop as tune_loop
from hexwire.ops.tune import model as tune_model
from hexwire.ops.tune import plot as tune_plot
from hexwire.record.mcap_log import McapLog
from hexwire.sim.scenario import harness as scenario
from hexwire.zsession import open_session
from zenoh_helpers import use_private_hub

ROOT = Path(__file__).resolve().parent.parent
T = 0.02
TRUE = {"a": 0.2, "b": 0.14, "c": 1.5, "d_off": 6, "d_head": 4}


def synthetic_samples(n=1500, seed=1):
    """A walk driven by random piecewise-constant commands through the model, simulated by
    python-control (not by the code under test)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    y = np.repeat(rng.uniform(-0.3, 0.3, n // 25 + 1), 25)[:n]
    rot = np.repeat(rng.uniform(-0.2, 0.2, n // 20 + 1), 20)[:n]

    def delayed_integrator(gain, delay):
        return control.tf([gain * T], np.polymul([1, -1], [1] + [0] * delay), T)

    heading = np.asarray(control.forced_response(delayed_integrator(TRUE["c"], TRUE["d_head"]), t, rot).outputs).ravel()
    offset = (np.asarray(control.forced_response(delayed_integrator(TRUE["a"], TRUE["d_off"]), t, y).outputs).ravel()
              + np.asarray(control.forced_response(delayed_integrator(TRUE["b"], 0), t, heading).outputs).ravel())
    return [tune_model.Sample(float(t[k]), float(offset[k]), float(heading[k]), float(y[k]), float(rot[k])) for k in range(n)]


@pytest.fixture(scope="module")
def model():
    return tune_model.fit(synthetic_samples(), horizon_s=0.2, max_delay_s=0.2)


@pytest.fixture()
def model_file(tmp_path, model):
    path = tmp_path / "model.json"
    tune_model.save(model, str(path))
    return str(path)


def test_fit_recovers_known_parameters(model):
    assert model.sample_time_s == pytest.approx(T)
    assert model.offset.delay_samples == TRUE["d_off"] and model.heading.delay_samples == TRUE["d_head"]
    assert model.offset.gains["y_gain_mps"] == pytest.approx(TRUE["a"], rel=1e-6)
    assert model.offset.gains["heading_gain_mps"] == pytest.approx(TRUE["b"], rel=1e-6)
    assert model.heading.gains["rotation_gain_radps"] == pytest.approx(TRUE["c"], rel=1e-6)
    assert model.offset.r2 > 0.999999 and model.heading.r2 > 0.999999


def test_fit_survives_quantised_measurements():
    samples = [tune_model.Sample(s.t_s, round(s.offset_m, 2), round(s.heading_rad, 2), s.y, s.rotation)
               for s in synthetic_samples(3000, seed=2)]
    m = tune_model.fit(samples, max_delay_s=0.2)
    assert m.y_gain == pytest.approx(TRUE["a"], rel=0.1)
    assert m.rotation_gain == pytest.approx(TRUE["c"], rel=0.1)


def test_model_file_round_trip(model, model_file):
    assert tune_model.load(model_file) == model


def write_recording(path, n_regulation):
    with open(path, "wb") as f:
        log = McapLog(f, {"robot": "hex1"})
        for k in range(n_regulation):
            msg = {"stamp_ns": k * 20_000_000, "seq": k, "offset_m": 0.01, "heading_rad": 0.0,
                   "offset_terms": {"p": 0, "i": 0, "d": 0, "out": 0}, "heading_terms": {"p": 0, "i": 0, "d": 0, "out": 0},
                   "command": {"x": 1.0, "y": 0.0, "rotation": 0.0}}
            log.write(schemas.key("brain_regulation", "hex1"), schemas.canonical_json(msg), k * 20_000_000)
        log.finish()


def test_model_refuses_a_recording_without_enough_samples(tmp_path, capsys):
    path = tmp_path / "short.mcap"
    write_recording(path, 10)
    with pytest.raises(tune_model.ModelError, match="10 walking regulation samples.*at least 50"):
        tune_model.fit_recording(str(path))
    assert main(["tune", "model", str(path)]) == 2
    assert "at least 50" in capsys.readouterr().err


def test_model_cli_on_the_goldens_together(tmp_path, capsys):
    out = tmp_path / "goldens-model.json"
    goldens = sorted(str(p) for p in (ROOT / "recordings").glob("*.mcap"))
    assert len(goldens) >= 4
    assert main(["tune", "model", *goldens, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"sample time {1000 / scenario.SENSOR_HZ:.1f} ms" in text and "R^2" in text and "RMS residual" in text
    m = tune_model.load(str(out))
    assert m.y_gain > 0 and m.rotation_gain > 0 and m.samples > 1000  # four goldens walked at 25 Hz
    assert m.source == ", ".join(goldens)


def test_recordings_fitted_together_keep_their_runs_apart():
    # the same file twice: the same windows twice, so the same least-squares gains as once; runs
    # joined across the files would add windows spanning the join
    path = str(ROOT / "recordings/l-turn.mcap")
    once, twice = tune_model.fit_recording(path), tune_model.fit_recordings([path, path])
    assert twice.samples == 2 * once.samples
    assert twice.y_gain == pytest.approx(once.y_gain, rel=1e-9)
    assert twice.rotation_gain == pytest.approx(once.rotation_gain, rel=1e-9)


def test_analyse_passes_the_default_gains(model, model_file, capsys):
    figures = tune_loop.analyse(brain_params.load(), model)
    assert all(f.stable for f in figures.values())
    assert all(f.gain_margin > 1 and f.phase_margin_deg > 0 for f in figures.values())
    assert main(["tune", "analyse", "--model", model_file]) == 0
    out = capsys.readouterr().out
    assert "overshoot" in out and "phase margin" in out and "NO" not in out


def test_analyse_flags_an_unstable_gain_set(model, model_file, tmp_path, capsys):
    p = brain_params.load()
    p["heading_pid"]["kp"] = 40.0
    figures = tune_loop.analyse(p, model)
    assert not figures["heading"].stable and figures["offset"].stable
    assert figures["heading"].max_pole_radius > 1 and figures["heading"].overshoot_pct is None
    path = tmp_path / "hot.json"
    path.write_text(json.dumps(p))
    assert main(["tune", "analyse", "--model", model_file, "--params", str(path)]) == 1
    out = capsys.readouterr().out
    assert "unstable" in out and "heading loop: MISSES unstable (closed-loop pole at radius" in out
    # --json: the figures with the limits each loop misses, and the target they are judged by
    assert main(["tune", "analyse", "--model", model_file, "--params", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["target"] == {"max_overshoot_pct": 10.0, "min_phase_margin_deg": 30.0, "min_gain_margin": 2.0}
    assert list(doc["heading"]["misses"]) == ["stable"] and doc["heading"]["stable"] is False
    assert doc["offset"]["misses"] == tune_loop.Target().misses(figures["offset"])


def figures(**kw) -> tune_loop.LoopFigures:
    good = dict(stable=True, rise_time_s=0.2, overshoot_pct=4.0, settling_time_s=1.0, steady_state_error=0.0,
                gain_margin=3.0, phase_margin_deg=50.0, max_pole_radius=0.9)
    return tune_loop.LoopFigures(**{**good, **kw})


@pytest.mark.parametrize("kw, misses", [
    ({}, {}),
    ({"gain_margin": float("inf"), "phase_margin_deg": float("inf")}, {}),   # no crossing: no margin to miss
    ({"overshoot_pct": 10.0, "phase_margin_deg": 30.0, "gain_margin": 2.0}, {}),  # on the limits is within them
    ({"overshoot_pct": 53.4, "gain_margin": 1.4}, {"overshoot_pct": "overshoot 53.4 % > 10 %",
                                                   "gain_margin": "gain margin 1.40 (2.9 dB) < 2 (6.0 dB)"}),
    ({"phase_margin_deg": 25.04}, {"phase_margin_deg": "phase margin 25.0 deg < 30 deg"}),
    ({"settling_time_s": None}, {"settling_time_s": "does not settle within 20 s"}),
    ({"overshoot_pct": float("nan")}, {"overshoot_pct": "overshoot nan % > 10 %"}),
    ({"stable": False, "overshoot_pct": None, "max_pole_radius": 1.02},
     {"stable": "unstable (closed-loop pole at radius 1.020 >= 1)"}),
])
def test_the_target_names_each_limit_missed_with_the_figure_and_the_limit(kw, misses):
    target = tune_loop.Target()
    assert target.misses(figures(**kw)) == misses
    assert target.meets(figures(**kw)) is (not misses)


def test_suggest_is_deterministic_and_improves_settling(model):
    p = brain_params.load()
    target = tune_loop.Target()
    for loop in tune_loop.LOOPS:
        current = tune_loop.analyse_loop(p[tune_loop.PID_GROUP[loop]], model, loop)
        g1, f1, tried = tune_loop.suggest_loop(p[tune_loop.PID_GROUP[loop]], model, loop, target)
        if loop == "heading":   # one repeat is enough to show the search is deterministic
            assert tune_loop.suggest_loop(p[tune_loop.PID_GROUP[loop]], model, loop, target) == (g1, f1, tried)
        assert tried == len(tune_loop.KP_FACTORS) * len(tune_loop.KD_FACTORS) * len(tune_loop.KI_FACTORS)
        assert target.meets(f1)
        assert not target.meets(current) or f1.settling_time_s < current.settling_time_s
        assert f1.overshoot_pct <= 10.0


@pytest.fixture()
def brain(monkeypatch):
    use_private_hub(monkeypatch)
    node = BrainNode(initial_state(), open_session(None), "hex9", "tune-test")
    thread = threading.Thread(target=node.run, daemon=True)
    thread.start()
    yield node
    node.stop()
    thread.join(5)
    node.close()


def test_apply_changes_the_gains_in_force_and_a_bad_value_is_refused(brain, model_file, capsys):
    ok, answer = tune.apply({"stamp_ns": 1, "seq": 0, "offset_pid": {"kp": 3.5}}, "hex9", None)
    assert ok and json.loads(answer)["offset_pid"]["kp"] == 3.5
    assert brain.state.params["offset_pid"]["kp"] == 3.5
    ok, answer = tune.apply({"stamp_ns": 2, "seq": 1, "heading_pid": {"kd": -1}}, "hex9", None)
    assert not ok and "'heading_pid.kd'" in answer
    assert brain.state.params["heading_pid"]["kd"] == brain_params.load()["heading_pid"]["kd"]

    assert main(["tune", "suggest", "--model", model_file, "--apply", "--robot", "hex9"]) == 0
    out = capsys.readouterr().out
    fragment = json.loads(out[out.index("{"):out.index("}\n}") + 3])
    assert "applied on hex/hex9/params/brain" in out
    for group in ("offset_pid", "heading_pid"):
        for k, v in fragment[group].items():
            assert brain.state.params[group][k] == v


def test_check_replay_prints_both_columns(model_file, capsys):
    assert main(["tune", "suggest", "--model", model_file, "--check-replay", str(ROOT / "recordings/corridor.mcap")]) == 0
    out = capsys.readouterr().out
    assert "current" in out and "suggested" in out and "rms_lateral_offset_m" in out and "offset.out" in out


@pytest.mark.parametrize("args, message", [
    (["analyse", "--model", "{m}", "--from-recording", "x.mcap"], "not both"),
    (["analyse", "--model", "/nonexistent/model.json"], "model file /nonexistent/model.json"),
    (["analyse", "--model", "{bad}"], "'heading.gains.rotation_gain_radps' must be a finite number"),
    (["analyse", "--from-recording", "/nonexistent.mcap"], "/nonexistent.mcap"),
    (["analyse", "--model", "{m}", "--params", "/nonexistent/params.json"], "--params"),
    (["suggest", "--model", "{m}", "--max-overshoot", "-5"], "--max-overshoot"),
    (["suggest", "--model", "{m}", "--check-replay", "/nonexistent.mcap"], "--check-replay"),
    (["model", "{m}"], "not a readable MCAP file"),
])
def test_bad_input_is_named(args, message, model_file, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    d = json.loads(Path(model_file).read_text())
    d["heading"]["gains"]["rotation_gain_radps"] = "fast"
    bad.write_text(json.dumps(d))
    argv = ["tune"] + [a.format(m=model_file, bad=bad) for a in args]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_analyse_plot_writes_the_step_and_bode_pngs_of_current_and_suggested_gains(model, model_file, tmp_path, capsys):
    out = tmp_path / "plots"
    assert main(["tune", "analyse", "--model", model_file, "--plot", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["bode_heading.png", "bode_offset.png", "step_heading.png", "step_offset.png"]
    for p in out.iterdir():
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000  # an image with curves and text, not a blank
    assert str(out / "bode_offset.png") in capsys.readouterr().out


def test_the_plotted_curves_are_the_analysed_loops(model):
    p = brain_params.load()
    for loop in tune_loop.LOOPS:
        gains = p[tune_loop.PID_GROUP[loop]]
        f = tune_loop.analyse_loop(gains, model, loop)
        s = tune_plot.step(gains, model, loop)
        assert s.stable == f.stable and 1.0 - s.y[-1] == pytest.approx(f.steady_state_error, abs=1e-9)
        b = tune_plot.bode(gains, model, loop)
        assert (b.gain_margin, b.phase_margin_deg) == pytest.approx((f.gain_margin, f.phase_margin_deg))
        # at the gain crossover drawn |L| is 1 and the phase is -180 + the phase margin
        i = int(np.argmin(np.abs(b.omega - b.crossover_radps)))
        assert abs(b.magnitude_db[i]) < 0.5
        assert b.phase_deg[i] == pytest.approx(-180 + f.phase_margin_deg, abs=3)
    hot = dict(p["heading_pid"], kp=40.0)
    assert not tune_plot.step(hot, model, "heading").stable


def test_analyse_plot_into_a_file_is_refused(model_file, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["tune", "analyse", "--model", model_file, "--plot", str(blocker / "sub")]) == 2
    assert "--plot" in capsys.readouterr().err


def test_margins_fall_back_to_the_polynomial_method_when_the_spline_refuses(model, monkeypatch):
    # python-control's 'best' margins fit a spline to the frequency response, and scipy refuses
    # some ("Invalid inputs"): the analysis gives the polynomial method's margins, not a crash
    real = tune_loop.control.stability_margins

    def refusing(L, method="best", **kw):
        if method == "best":
            raise ValueError("Invalid inputs.")
        return real(L, method=method, **kw)

    monkeypatch.setattr(tune_loop.control, "stability_margins", refusing)
    figures = tune_loop.analyse(brain_params.load(), model)
    assert all(f.gain_margin is not None and f.phase_margin_deg is not None for f in figures.values())
