"""The stand-up fits where a person puts the robot (issue 27): from the folded legs of power-on to the
standard stance no foot goes further from the body centre than the stance's own (sim/standup.py,
robot.json motor.standup), so no start pose within the jitter of the bench and the done-when of
issue 27 (+-0.12 m and +-0.4 rad off the start tile's centre and heading) is refused on the generated
mazes, and the simulator's own stand-up follows the model the start-pose check uses."""

import math
import random

import pytest

from hexwire import schemas
from hexwire.maze import parse
from hexwire.sim import standup
from hexwire.sim.mazegen import generate
from hexwire.sim.options import FOOT_MARGIN_M, check_start_pose
from hexwire.sim.simulator import Simulator
from sim_helpers import MAZES, need_host_libs

ROBOT = schemas.robot()
JITTER_M, JITTER_RAD = 0.12, 0.4


def stance_m() -> float:
    """the standard stance's farthest foot from the body centre"""
    legs = ROBOT["legs"]
    return max(math.hypot(legs["mounts"][n]["x"] + f["x"], legs["mounts"][n]["y"] + f["y"])
               for n, f in ((n, legs["neutral_feet"][n]) for n in legs["order"]))


def test_no_foot_goes_wider_than_the_standard_stance_from_power_on_to_standing():
    legs = ROBOT["legs"]
    assert stance_m() == pytest.approx(0.2382, abs=1e-4)
    assert standup.farthest_m() <= stance_m() + 0.0005
    poses = standup.standup_poses()
    assert [p[0][2] for p in poses] == sorted((p[0][2] for p in poses), reverse=True)   # each lower: the body rises
    assert poses[-1] == [(legs["neutral_feet"][n]["x"], legs["neutral_feet"][n]["y"], legs["grounded_height"])
                         for n in legs["order"]]   # the last is the standard stance
    # the first pose is lower than the folded feet of power-on: it lifts the body
    assert poses[0][0][2] < float(ROBOT["sim"]["power_on"]["height"])
    # the start tile's walls stay clear of the farthest foot wherever the jitter puts the centre
    tile = float(ROBOT["maze"]["tile_m"])
    assert standup.farthest_m() + float(ROBOT["sim"]["foot_radius"]) + FOOT_MARGIN_M < tile / 2 - JITTER_M


def test_no_start_pose_within_the_jitter_is_refused_on_the_generated_mazes():
    rng = random.Random("test_sim_standup")
    checked = 0
    for n in range(3, 9):
        for loops in (0, 3):
            for seed in (0, 1, 2):
                maze = parse(generate(n, n, seed=seed, loops=loops, far_start=True))
                x, y = maze.cell_centre(*maze.start)
                h = maze.start_heading
                corners = [(dx, dy, dh) for dx in (-JITTER_M, JITTER_M) for dy in (-JITTER_M, JITTER_M)
                           for dh in (-JITTER_RAD, -JITTER_RAD / 2, 0.0, JITTER_RAD / 2, JITTER_RAD)]
                drawn = [(rng.uniform(-JITTER_M, JITTER_M), rng.uniform(-JITTER_M, JITTER_M),
                          rng.uniform(-JITTER_RAD, JITTER_RAD)) for _ in range(5)]
                for dx, dy, dh in corners + drawn:
                    check_start_pose(maze, (x + dx, y + dy, h + dh))   # OptionError names the foot and the wall
                    checked += 1
    assert checked == 36 * 25


def test_the_simulator_stands_up_as_the_model_says_in_a_corner_of_the_jitter():
    """0.12 m off the corridor's centre towards its north wall, 0.12 m along it and yawed 0.4 rad:
    standing up touches nothing, the body rises at each pose and does not move, and every foot's
    farthest point from the body centre is the model's within 2 mm."""
    need_host_libs()
    pose = (0.52, 0.52, 0.4)
    sim = Simulator(MAZES / "corridor.maze", seed=0, start_pose=pose)
    farthest, heights, states = [0.0] * 6, [], []
    while sim.time_s < 2.0:
        sim.advance(0.01)
        farthest = [max(f, math.hypot(x, y)) for f, (x, y, _) in zip(farthest, sim.feet())]
        heights.append(sim.body.height)
        states.append(sim.motor.state_name())
    assert states[-1] == "ready"
    model = [max(math.hypot(x, y) for x, y in path) for path in standup.feet_path()]
    assert farthest == pytest.approx(model, abs=0.002)
    assert heights[0] == pytest.approx(-float(ROBOT["sim"]["power_on"]["height"]), abs=0.001)
    assert heights[-1] == pytest.approx(-float(ROBOT["legs"]["grounded_height"]), abs=0.001)
    assert all(b >= a - 0.0005 for a, b in zip(heights, heights[1:]))   # it only rises
    assert sim.scorer.collisions == 0
    assert sim.body.pose() == pytest.approx(pose, abs=0.002)
