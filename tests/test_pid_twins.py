"""The PID twins (issue 13): ops-console/tune/loop.py's pid_tf, the brain's regulator as a discrete
transfer function, against brain/pid.py's pid_step run step by step on the same input. With the
clamps out of reach (and so the anti-windup idle) the regulator is linear, so both must give the
same output sequence to 1e-9: for a step, an impulse and a random input, for several gain sets
including the shipped brain/params.json, at several sample times. The regulator starts at rest on
a zero measurement (last_measurement 0.0), which is the transfer function's zero initial state."""

import control
import numpy as np
import pytest

from hexwire.brain import params as brain_params
from hexwire.brain.pid import PidState, pid_step
from hexwire.ops.tune.loop import pid_tf

N = 300
AMPLITUDE = 1e-3  # error in m or rad: small enough that no clamp is reached (checked every step)
WIDE = {"i_limit": 1e6, "out_limit": 1e6}


def _gain_sets():
    shipped = brain_params.load()
    sets = [(f"shipped_{g}", dict(shipped[g])) for g in ("offset_pid", "heading_pid")]
    sets += [
        ("p_only", {"kp": 1.5, "ki": 0.0, "kd": 0.0, "d_filter_s": 0.3, **WIDE}),
        ("i_heavy", {"kp": 0.3, "ki": 2.5, "kd": 0.0, "d_filter_s": 0.3, **WIDE}),
        ("d_fast_filter", {"kp": 0.8, "ki": 0.2, "kd": 1.2, "d_filter_s": 0.02, **WIDE}),
        ("d_unfiltered", {"kp": 0.0, "ki": 0.0, "kd": 0.4, "d_filter_s": 0.0, **WIDE}),
        ("all_large", {"kp": 7.0, "ki": 3.0, "kd": 2.0, "d_filter_s": 0.5, **WIDE}),
    ]
    return sets


def _inputs():
    rng = np.random.default_rng(13)
    step = np.ones(N)
    impulse = np.zeros(N)
    impulse[0] = 1.0
    return [("step", step), ("impulse", impulse), ("random", rng.uniform(-1.0, 1.0, N))]


def run_pid(gains: dict, errors: np.ndarray, dt: float) -> np.ndarray:
    state = PidState(0.0, 0.0, 0.0)  # at rest on a zero measurement
    out = []
    for e in errors:
        state, terms = pid_step(gains, state, -float(e), dt)
        # linear range: no clamp and no anti-windup acted on this step
        assert abs(terms.i) < gains["i_limit"] and abs(terms.p + terms.i + terms.d) < gains["out_limit"], terms
        assert terms.out == terms.p + terms.i + terms.d
        out.append(terms.out)
    return np.array(out)


def run_tf(gains: dict, errors: np.ndarray, dt: float) -> np.ndarray:
    sys = pid_tf(gains, dt)
    resp = control.forced_response(sys, T=np.arange(len(errors)) * dt, U=errors)
    return np.asarray(resp.outputs, dtype=float).reshape(-1)


@pytest.mark.parametrize("dt", [0.02, 0.05, 0.1])
@pytest.mark.parametrize("name, gains", _gain_sets(), ids=[n for n, _ in _gain_sets()])
def test_pid_step_and_its_transfer_function_agree(name, gains, dt):
    for kind, shape in _inputs():
        errors = AMPLITUDE * shape
        got, want = run_pid(gains, errors, dt), run_tf(gains, errors, dt)
        diff = np.abs(got - want)
        k = int(np.argmax(diff))
        assert diff[k] <= 1e-9, (f"{name} dt={dt} {kind}: sample {k}: pid_step {got[k]!r} vs pid_tf {want[k]!r}"
                                 f" (scaled to a unit input: {got[k] / AMPLITUDE!r} vs {want[k] / AMPLITUDE!r})")


def test_the_comparison_sees_a_wrong_transfer_function():
    """The check has teeth: a backward-Euler integral (ki*T/(z-1), one sample late) is caught."""
    gains, dt = brain_params.load()["offset_pid"], 0.05
    wrong = control.tf([gains["kp"]], [1], dt) + control.tf([gains["ki"] * dt], [1, -1], dt)
    errors = AMPLITUDE * np.ones(N)
    right = run_pid({**gains, "kd": 0.0}, errors, dt)
    bad = np.asarray(control.forced_response(wrong, T=np.arange(N) * dt, U=errors).outputs).reshape(-1)
    assert np.max(np.abs(right - bad)) > 1e-6
