"""sim/leg_clearance.py: the 3-D segment distance against cases worked by hand, the legs' chains
against the foot the kinematics give, and the least clearance of a run with its pair."""

import math

import numpy as np
import pytest

from hexwire import schemas
from hexwire.sim import kinematics
from hexwire.sim.leg_clearance import LegClearance, segment_distances


def d(p1, q1, p2, q2) -> float:
    return float(segment_distances(*(np.array([v], float) for v in (p1, q1, p2, q2)))[0])


@pytest.mark.parametrize("p1,q1,p2,q2,want", [
    ((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), 1.0),               # parallel, side by side
    ((0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), 1.0),               # collinear, end to end
    ((0, 0, 0), (1, 0, 0), (0.5, -1, 1), (0.5, 1, 1), 1.0),          # crossing over, one above
    ((0, 0, 0), (1, 0, 0), (0.5, -1, 0), (0.5, 1, 0), 0.0),          # crossing
    ((0, 0, 0), (1, 0, 0), (2, 1, 0), (2, 3, 0), math.sqrt(2)),      # end to end, skewed
    ((0, 0, 0), (1, 0, 0), (-1, -1, 0), (-1, 1, 0), 1.0),            # the second beside the first's start
])
def test_segment_distance_against_hand_worked_cases(p1, q1, p2, q2, want):
    assert d(p1, q1, p2, q2) == pytest.approx(want, abs=1e-12)
    assert d(p2, q2, p1, q1) == pytest.approx(want, abs=1e-12)


def test_segment_distance_against_dense_sampling():
    rng = np.random.default_rng(4)
    for _ in range(200):
        p1, q1, p2, q2 = rng.uniform(-1, 1, (4, 3))
        t = np.linspace(0, 1, 401)
        a = p1 + (q1 - p1) * t[:, None]
        b = p2 + (q2 - p2) * t[:, None]
        sampled = np.min(np.linalg.norm(a[:, None] - b[None, :], axis=2))
        exact = d(p1, q1, p2, q2)
        assert exact <= sampled + 1e-12 and sampled - exact < 0.01


def test_a_legs_chain_ends_at_its_foot_with_its_segment_lengths():
    seg = schemas.robot()["legs"]["segments"]
    for leg in kinematics.legs():
        servos = leg.servo_positions(leg.mx + 0.1, leg.my + 0.05, -0.12)
        j = leg.joints(*servos)
        assert j.shape == (4, 3)
        assert j[-1] == pytest.approx(leg.foot(*servos), abs=1e-12)
        lengths = np.linalg.norm(np.diff(j, axis=0), axis=1)
        assert lengths == pytest.approx([seg["coxa"], seg["femur"], seg["tibia"]], abs=1e-12)


def test_the_run_keeps_the_least_clearance_and_its_pair():
    legs = kinematics.legs()
    lc = LegClearance(legs)
    stance = [leg.servo_positions(*(np.array([leg.mx, leg.my]) + 0.15 * np.array([math.cos(leg.yaw), math.sin(leg.yaw)])), -0.13)
              for leg in legs]
    lc.add(stance)
    far = lc.least
    # swing lf back toward lm: their tibias close in, and only that pair
    lf, lm = legs[0], legs[2]
    moved = list(stance)
    moved[0] = lf.servo_positions(lm.mx + 0.06, lm.my + 0.1, -0.13)
    lc.add(moved)
    lc.add(stance)
    assert lc.least < far and lc.least_pair == "lf-lm"
    assert lc.least == pytest.approx(float(lc.distances([moved])[0][0]))
