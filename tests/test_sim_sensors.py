"""Sensor models (datasheet curves, ADC, LIDAR pulse timing), ray casts and scoring."""

import math

import numpy as np
import pytest

from hexwire import schemas
from hexwire import maze
from hexwire.sim.geometry import Walls
from hexwire.sim.scoring import Scorer
from hexwire.sim.sensors import Adc, IrCurve, Lidar
from hexwire.maze import MAZES_DIR

ROBOT = schemas.robot()
MAZES = MAZES_DIR


def test_gp2y0a02yk_curve_meets_its_datasheet_figures():
    c = IrCurve("GP2Y0A02YK")
    assert c.voltage(1.50) == pytest.approx(0.40)             # Vo at L = 150 cm, typical
    assert c.voltage(0.20) - c.voltage(1.50) == pytest.approx(2.05)  # delta Vo 150 -> 20 cm, typical
    assert c.period_ns == 38_300_000
    volts = [c.voltage(d / 100) for d in range(15, 400, 5)]
    assert all(a > b for a, b in zip(volts, volts[1:]) if b > c.floor)  # falls with distance past the peak
    assert c.voltage(math.inf) == c.floor and c.voltage(0.10) < c.voltage(0.15)


def test_gp2d120_curve():
    c = IrCurve("GP2D120")
    assert c.voltage(0.30) == pytest.approx(0.40)
    assert c.voltage(0.04) - c.voltage(0.30) == pytest.approx(2.25)


def test_adc_is_the_atmega_10_bit_conversion():
    adc = Adc()
    assert [adc.convert(v) for v in (0.0, 2.5, 4.999, 5.5, -1.0)] == [0, 512, 1023, 1023, 0]


@pytest.mark.parametrize("model", ["GP2Y0A02YK", "GP2D120"])
def test_firmware_calibration_reads_the_curve_within_the_sensors_accuracy(model):
    """The sensor unit's calibration (robot.json ir_calibration, cm = k a^p) applied to the
    simulated, noise-free ADC values stays within the datasheet's spread over the valid window."""
    cal = ROBOT["ir_calibration"][model]
    curve, adc = IrCurve(model), Adc()
    for cm in np.linspace(cal["min_cm"] + 1, cal["max_cm"] - 1, 40):
        a = adc.convert(curve.voltage(cm / 100))
        got = cal["k"] * a ** cal["p"]
        assert got == pytest.approx(cm, rel=curve.accuracy, abs=1.0), (model, cm, a, got)


def test_lidar_pulses_are_10_us_per_cm_and_repeat_continuously():
    lid = Lidar(ROBOT["sensors"]["lidar"], np.random.default_rng(0))
    lid.noise_cm = 0.0
    t = lid.next_ns
    rises = []
    for _ in range(10):
        assert lid.edge(t, 1.234) == 1
        rises.append(t)
        width = lid.next_ns - t
        assert width == 123 * 10_000
        t = lid.next_ns
        assert lid.edge(t, None) == 0
        t = lid.next_ns
    periods = np.diff(rises)
    assert (periods == round(1e9 / ROBOT["sim"]["lidar"]["rate_hz"])).all()
    # far: the pulse is long, and the low time after it keeps its minimum
    assert lid.edge(t, 30.0) == 1 and lid.next_ns - t == 3000 * 10_000
    t = lid.next_ns
    lid.edge(t, None)
    assert lid.next_ns - t == ROBOT["sim"]["lidar"]["min_low_us"] * 1000
    # nothing within range: the no-return reading
    assert lid.pulse_cm(math.inf) == ROBOT["sensors"]["lidar"]["no_return_cm"]


def test_lidar_noise_is_seeded():
    a = Lidar(ROBOT["sensors"]["lidar"], np.random.default_rng(3))
    b = Lidar(ROBOT["sensors"]["lidar"], np.random.default_rng(3))
    da = [a.pulse_cm(2.0) for _ in range(50)]
    assert da == [b.pulse_cm(2.0) for _ in range(50)]
    assert len(set(da)) > 1 and all(abs(d - 200) <= 5 for d in da)


def test_ray_casts_in_the_corridor():
    m = maze.load(MAZES / "corridor.maze")
    w = Walls(m.segments)
    assert w.ray(0.4, 0.4, 0.0) == math.inf          # out through the exit
    assert w.ray(0.4, 0.4, math.pi / 2) == pytest.approx(0.4)
    assert w.ray(0.4, 0.3, -math.pi / 2) == pytest.approx(0.3)
    assert w.ray(0.4, 0.4, math.pi) == pytest.approx(0.4)
    assert w.ray(1.0, 0.4, math.atan2(0.4, 0.4)) == pytest.approx(0.4 * math.sqrt(2))


def test_scoring_counts_each_contact_once_and_tracks_clearance_path_and_offset():
    m = maze.load(MAZES / "corridor.maze")
    w = Walls(m.segments)
    sc = Scorer(m, w, 0.4, 0.4)
    far = [(0.4, 0.4)]
    sc.update(0.4, 0.4, 0.0, far, 0.01)
    # the footprint reaches 0.12 m back: 0.28 m clear of the west wall behind it
    assert sc.min_clearance == pytest.approx(0.28) and sc.collisions == 0
    sc.update(0.9, 0.45, 0.0, far, 0.01)
    sc.update(1.0, 0.71, 0.0, far, 0.01)   # the body's side touches the north wall (0.71 + 0.10 > 0.8)
    sc.update(1.0, 0.72, 0.0, far, 0.01)   # still touching: the same collision
    assert sc.collisions == 1 and sc.min_clearance == 0.0
    sc.update(1.0, 0.4, 0.0, far, 0.01)             # clear again
    sc.update(1.0, 0.4, 0.0, [(1.0, 0.795)], 0.01)  # a foot touching the wall is a new one
    assert sc.collisions == 2
    assert sc.path_length == pytest.approx(math.hypot(0.5, 0.05) + math.hypot(0.1, 0.26) + 0.01 + 0.32)
    offsets = [0.0, 0.05, 0.31, 0.32, 0.0, 0.0]
    assert sc.rms_centre_offset == pytest.approx(math.sqrt(sum(o * o for o in offsets) / 6))
    assert not sc.exited
    sc.update(3.3, 0.4, 0.0, far, 0.01)
    assert sc.exited
