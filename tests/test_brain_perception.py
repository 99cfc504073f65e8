"""Perception: wall angles, heading and lateral offset from known side-IR readings (reference 2.2)."""

import math

import pytest

from hexwire.brain import params
from hexwire.brain.perception import OPEN, UNKNOWN, WALL, Geometry, perceive, seen_openings
from hexwire.ground import DOWN_IR, ground_ahead

GEO = Geometry.from_schemas()
TH = params.load()["thresholds"]


def readings(psi, offset, left_wall=0.4, right_wall=0.4, lidar=1.1, down=None):
    """Exact side-IR distances for a robot yawed psi (ccw) and displaced `offset` (left) between
    straight walls left_wall and right_wall metres from the corridor's centre line."""
    a, b = GEO.ir_half_fore_aft_m, GEO.ir_half_lateral_m
    out = {"stamp_ns": 0, "seq": 0, "ir_down": down, "lidar": lidar}
    for name, x, side in (("fl", a, 1), ("bl", -a, 1), ("fr", a, -1), ("br", -a, -1)):
        sensor_y = offset + x * math.sin(psi) + side * b * math.cos(psi)
        wall = left_wall if side > 0 else -right_wall
        out[f"ir_{name}"] = round((wall - sensor_y) * side / math.cos(psi), 6)
    return out


def test_centred_and_straight():
    p = perceive(readings(0.0, 0.0), TH, GEO)
    assert p.left.state == p.right.state == WALL
    assert p.left.distance_m == pytest.approx(0.4) and p.right.distance_m == pytest.approx(0.4)
    assert p.heading_rad == pytest.approx(0.0, abs=1e-9)
    assert p.offset_m == pytest.approx(0.0, abs=1e-9)
    assert readings(0.0, 0.0)["ir_fl"] == pytest.approx(0.32)


@pytest.mark.parametrize("psi", [-0.3, -0.1, 0.05, 0.2])
@pytest.mark.parametrize("offset", [-0.1, 0.0, 0.07])
def test_angle_and_offset_from_both_walls(psi, offset):
    p = perceive(readings(psi, offset), TH, GEO)
    assert p.left.angle_rad == pytest.approx(psi, abs=1e-5)
    assert p.right.angle_rad == pytest.approx(psi, abs=1e-5)
    assert p.heading_rad == pytest.approx(psi, abs=1e-5)
    assert p.offset_m == pytest.approx(offset, abs=1e-5)


def test_sign_convention_matches_2016():
    """Nose to the left (ccw): FL < BL and FR > BR, and the heading is positive."""
    r = readings(0.1, 0.0)
    assert r["ir_fl"] < r["ir_bl"] and r["ir_fr"] > r["ir_br"]
    assert perceive(r, TH, GEO).heading_rad > 0


def test_offset_from_one_wall_when_the_other_side_is_open():
    r = readings(0.05, 0.06)
    r["ir_fr"] = r["ir_br"] = None
    p = perceive(r, TH, GEO)
    assert p.right.state == OPEN and p.right.distance_m is None
    assert p.offset_m == pytest.approx(0.06, abs=1e-5)
    assert p.heading_rad == pytest.approx(0.05, abs=1e-5)
    r = readings(-0.05, -0.04)
    r["ir_fl"] = r["ir_bl"] = 1.12          # the far wall of the tile beside: an opening
    p = perceive(r, TH, GEO)
    assert p.left.state == OPEN
    assert p.offset_m == pytest.approx(-0.04, abs=1e-5)


def test_out_of_range_is_no_wall_not_2_55_m():
    r = readings(0.0, 0.0)
    r["ir_fl"] = r["ir_bl"] = r["ir_fr"] = r["ir_br"] = None
    p = perceive(r, TH, GEO)
    assert p.left.state == p.right.state == OPEN
    assert p.offset_m is None and p.heading_rad is None


def test_one_sensor_of_a_side_out_of_range_gives_no_angle():
    """The 2016 code would have read atan((2.55 - 0.3) / 0.14), about 86 degrees."""
    r = readings(0.0, 0.0)
    r["ir_fl"] = None
    p = perceive(r, TH, GEO)
    assert p.left.state == UNKNOWN and p.left.angle_rad is None
    assert p.heading_rad == pytest.approx(0.0, abs=1e-9)
    assert p.offset_m == pytest.approx(0.0, abs=1e-9)


def test_wall_seen_through_a_corner_is_not_a_straight_wall():
    r = readings(0.0, 0.0)
    r["ir_fl"] = 0.55                       # front sensor on the next tile's wall end
    p = perceive(r, TH, GEO)
    assert p.left.state == WALL and p.left.angle_rad is None
    assert p.heading_rad == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("lidar,ahead,lidar_m", [
    (None, OPEN, None), (0.30, WALL, 0.30), (1.10, OPEN, 1.10), (0.01, OPEN, None)])
def test_ahead_from_the_lidar(lidar, ahead, lidar_m):
    p = perceive(readings(0.0, 0.0, lidar=lidar), TH, GEO)
    assert (p.ahead, p.lidar_m) == (ahead, lidar_m)


def test_nothing_seen_outside_the_maze():
    r = readings(0.0, 0.0, lidar=None)
    r.update(ir_fl=None, ir_bl=None, ir_fr=None, ir_br=None)
    assert perceive(r, TH, GEO).sees_nothing
    r["lidar"] = 0.01                       # LIDAR-Lite: 1 cm when no echo comes back
    assert perceive(r, TH, GEO).sees_nothing
    assert not perceive(readings(0.0, 0.0, lidar=None), TH, GEO).sees_nothing


def down_for(height_m, raised_m=0.0):
    """The down IR's reading when its beam meets something height_m above the floor (standing, or
    with the body raised_m higher)."""
    return round((DOWN_IR.height_m + raised_m - height_m) / math.sin(DOWN_IR.pitch_rad), 6)


def test_a_bar_ahead_from_the_down_ir():
    floor = perceive(readings(0, 0, lidar=1.9, down=down_for(0.0)), TH, GEO)
    assert floor.bar is None and not floor.obstacle
    bar = perceive(readings(0, 0, lidar=1.9, down=down_for(0.04)), TH, GEO)
    assert bar.bar.height_m == pytest.approx(0.04, abs=1e-5) and not bar.obstacle
    assert bar.bar.ahead_m == pytest.approx(ground_ahead(down_for(0.04)).ahead_m)
    assert seen_openings(bar)[1] is True            # a bar is crossed, not a wall
    assert perceive(readings(0, 0, lidar=1.9, down=None), TH, GEO).bar is None  # unknown, never a bar


def test_ground_too_high_to_step_over_is_a_wall_ahead():
    high = perceive(readings(0, 0, lidar=1.9, down=down_for(TH["obstacle_max_m"] + 0.01)), TH, GEO)
    assert high.obstacle and high.bar is None and seen_openings(high)[1] is False


def test_a_wall_ahead_under_the_beam_is_no_bar():
    """The beam meets a wall close ahead as high ground: the LIDAR, seeing that wall, says which."""
    g = ground_ahead(down_for(0.05))
    wall_there = g.ahead_m - GEO.lidar_x_m
    p = perceive(readings(0, 0, lidar=round(wall_there, 3), down=down_for(0.05)), TH, GEO)
    assert p.bar is None and not p.obstacle
    p = perceive(readings(0, 0, lidar=round(wall_there + 0.3, 3), down=down_for(0.05)), TH, GEO)
    assert p.bar is not None
