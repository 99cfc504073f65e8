"""The down IR (issue 27): its beam in the maze (sim/beam.py: floor, a bar's top and face, a wall,
nothing in range), its place in robot.json (within the GP2D120's window, ahead of the front feet),
the ground ahead it reads (hexwire/ground.py, the edge's sensor/ground body), and in the simulator
with both firmwares: standing before a bar it reads otherwise than on open floor."""

import math

import pytest

from hexwire import schemas
from hexwire.edge import messages
from hexwire.ground import DOWN_IR, DownIr, Ground, ground_ahead
from hexwire.maze import Bar, parse
from hexwire.sim.beam import beam
from hexwire.sim.geometry import Walls
from hexwire.sim.sensors import Adc, IrCurve
from hexwire.sim.simulator import Simulator
from sim_helpers import HZ, Master2016

ROBOT = schemas.robot()
PITCH, Z = 0.7, 0.15  # a beam as robot.json's, from its height standing
NO_WALLS = Walls([])
FLOOR = Z / math.sin(PITCH)
STANDING_FLOOR = DOWN_IR.height_m / math.sin(DOWN_IR.pitch_rad)  # robot.json's beam, standing


def bar(x0, x1, height, y0=-1.0, y1=1.0):
    return Bar(0, 0, "ew", x0, y0, x1, y1, height)


def test_the_beam_meets_the_floor_a_bar_top_a_bar_face_and_a_wall():
    assert beam(0.0, 0.0, Z, 0.0, PITCH, NO_WALLS, []) == pytest.approx(FLOOR)
    spot = FLOOR * math.cos(PITCH)  # 0.178 m ahead
    top = (Z - 0.04) / math.sin(PITCH)
    assert beam(0.0, 0.0, Z, 0.0, PITCH, NO_WALLS, [bar(0.10, 0.20, 0.04)]) == pytest.approx(top)
    face = 0.16 / math.cos(PITCH)  # the near face 0.16 m ahead, met 1.5 cm up: below the top
    assert beam(0.0, 0.0, Z, 0.0, PITCH, NO_WALLS, [bar(0.16, 0.26, 0.04)]) == pytest.approx(face)
    wall = Walls([(0.10, -1.0, 0.10, 1.0)])  # a wall is taller than the beam ever is
    assert beam(0.0, 0.0, Z, 0.0, PITCH, wall, []) == pytest.approx(0.10 / math.cos(PITCH))
    assert beam(0.0, 0.0, Z, 0.0, PITCH, Walls([(0.5, -1.0, 0.5, 1.0)]), []) == pytest.approx(FLOOR)  # beyond the spot
    # what the beam does not reach: a bar past the spot, beside it, behind a wall, behind the robot
    assert beam(0.0, 0.0, Z, 0.0, PITCH, NO_WALLS, [bar(spot + 0.01, spot + 0.1, 0.04)]) == pytest.approx(FLOOR)
    assert beam(0.0, 0.0, Z, 0.0, PITCH, NO_WALLS, [bar(0.10, 0.20, 0.04, 0.05, 0.50)]) == pytest.approx(FLOOR)
    assert beam(0.0, 0.0, Z, 0.0, PITCH, Walls([(0.05, -1.0, 0.05, 1.0)]), [bar(0.10, 0.20, 0.04)]) \
        == pytest.approx(0.05 / math.cos(PITCH))
    assert beam(0.0, 0.0, Z, math.pi, PITCH, NO_WALLS, [bar(0.10, 0.20, 0.04)]) == pytest.approx(FLOOR)
    # heading and position count: from (1, 2) looking north at a bar across y 2.10..2.20
    assert beam(1.0, 2.0, Z, math.pi / 2, PITCH, NO_WALLS, [Bar(0, 0, "ns", 0.6, 2.10, 1.4, 2.20, 0.05)]) \
        == pytest.approx((Z - 0.05) / math.sin(PITCH))


def test_nothing_within_reach_reads_beyond_the_range_out_of_range_on_the_adc():
    assert beam(0.0, 0.0, Z, 0.0, 0.0, NO_WALLS, []) == math.inf       # level, no wall
    assert beam(0.0, 0.0, Z, 0.0, -0.2, NO_WALLS, []) == math.inf      # rising
    assert beam(0.0, 0.0, Z, 0.0, math.pi / 2, Walls([(0.0, -1, 0.0, 1)]), []) == pytest.approx(Z)  # straight down
    far = beam(0.0, 0.0, 0.40, 0.0, PITCH, NO_WALLS, [])                # a body high up: the floor beyond 30 cm
    cal = ROBOT["ir_calibration"]["GP2D120"]
    assert far > cal["max_cm"] / 100
    curve, adc = IrCurve("GP2D120"), Adc()
    for distance in (far, math.inf):
        raw = adc.convert(curve.voltage(distance))
        assert raw <= cal["min_adc"] or cal["k"] * raw ** cal["p"] >= cal["max_cm"]  # the unit says out of range


def test_the_mount_puts_the_floor_inside_the_window_and_ahead_of_the_front_feet():
    legs, down = ROBOT["legs"], ROBOT["sensors"]["ir"]["down"]
    cal = ROBOT["ir_calibration"][down["model"]]
    assert down["model"] == "GP2D120" and down["port"] == 0
    standing = down["z"] - legs["grounded_height"]
    floor = standing / math.sin(down["pitch"])
    # as far ahead as the window lets it look (the stop after a bar is seen takes centimetres), 2 cm short of its end
    assert 0.25 <= floor <= 0.28 and cal["min_cm"] / 100 < floor < cal["max_cm"] / 100 - 0.02
    tallest = ROBOT["maze"]["obstacle_h_max_m"]
    assert (standing - tallest) / math.sin(down["pitch"]) > cal["min_cm"] / 100
    spot = down["x"] + floor * math.cos(down["pitch"])
    front = max(m["x"] + legs["neutral_feet"][n]["x"] for n, m in legs["mounts"].items())
    landing = front + ROBOT["motor"]["gait"]["max_step_translation"] / 2  # half a step ahead of neutral
    assert spot - landing > 0.10, (spot, landing)


def test_the_ground_ahead_is_the_height_and_place_the_reading_says():
    assert DOWN_IR == DownIr.from_robot(ROBOT) == pytest.approx((0.13, 0.12, 0.45))  # x, height standing, pitch
    g = ground_ahead(STANDING_FLOOR)
    assert isinstance(g, Ground) and g.height_m == pytest.approx(0.0, abs=1e-12)
    assert g.ahead_m == pytest.approx(0.13 + STANDING_FLOOR * math.cos(DOWN_IR.pitch_rad))
    assert ground_ahead((DOWN_IR.height_m - 0.04) / math.sin(DOWN_IR.pitch_rad)).height_m == pytest.approx(0.04)
    assert ground_ahead(0.2, DownIr(0.0, 0.2, math.pi / 2)) == pytest.approx((0.0, 0.0))
    assert ground_ahead(None) is None
    for bad in (math.nan, math.inf, -0.01, "0.2", True):
        with pytest.raises(ValueError, match="ir_down"):
            ground_ahead(bad)
    # the edge's sensor/ground body: both null when the down IR is out of range, never 0
    body = messages.sensor_ground({"ir_down": None})
    assert body == {"height_m": None, "ahead_m": None, "unit": "m"}
    schemas.validate("sensor_ground", {"stamp_ns": 0, "seq": 0, **body})
    body = messages.sensor_ground({"ir_down": 0.21})
    assert body == {"height_m": ground_ahead(0.21).height_m, "ahead_m": ground_ahead(0.21).ahead_m, "unit": "m"}


CORRIDOR_BAR = """# obstacle_h: 0.04
+--+--+--+--+
|>     ==    
+--+--+--+--+
"""


def read_down(x):
    """The sensor unit's ir_down (the firmware's filtered, calibrated cm) standing at x in the
    corridor with a bar across x 1.95..2.05, and the true beam length, after the stand-up."""
    sim = Simulator(parse(CORRIDOR_BAR, "corridor-bar.maze"), seed=0, start_pose=(x, 0.4, 0.0))
    sim.advance(4.0)
    frame = Master2016(lambda unit, mosi: sim.spi_transfer(unit, HZ, mosi)).ask("sensor", 0x24)
    assert sim.obstacle_contacts == 0 and max(f[0] for f in sim.body.feet_world) < 1.95  # every foot before the bar
    return frame["ir_down"], next(s for s in sim.ir if s.name == "down").distance_m


def test_standing_before_a_bar_the_down_ir_reads_its_face_not_the_floor():
    floor, floor_true = read_down(1.55)   # the spot 1.93 m: the floor before the bar
    before, before_true = read_down(1.62)  # the spot would be 2.00 m: the beam meets the bar's near face
    assert floor_true == pytest.approx(STANDING_FLOOR, abs=0.002)
    assert before_true == pytest.approx((1.95 - 1.62 - 0.13) / math.cos(DOWN_IR.pitch_rad), abs=0.002)
    accuracy = ROBOT["sim"]["ir_curves"]["GP2D120"]["accuracy_frac"]
    assert floor == pytest.approx(floor_true, rel=accuracy) and before == pytest.approx(before_true, rel=accuracy)
    assert before < floor and ground_ahead(before).height_m > ground_ahead(floor).height_m + 0.01
