"""Issue 16's less ideal world: the scenario with slip 0.05 and start poses off the start tile's
centre and heading (within the bench's jitter, +-0.12 m and +-0.4 rad). Yawed 0.4 rad and 0.1 m
towards the wall it is yawed to, the brain once took the start tile for a dead end (its LIDAR met
the side wall); now it squares up and centres first (brain/core.py), and these run out without a
collision. bench/bench_brain.py has the figures over many mazes."""

from pathlib import Path

import pytest
from reference_explorer import best_and_worst, side_of
from test_reference_explorer import T_JUNCTION

from hexwire.sim import Simulator
from hexwire.maze import MAZES_DIR, load, parse
from hexwire.sim.simulator import SimError
from hexwire.sim.scenario import harness as scenario

pytestmark = pytest.mark.skipif(not (Path(__file__).resolve().parents[1] / "build" / "host" / "libmotor.so").is_file(),
                                reason="firmware host libraries not built (make host-libs)")

SLIP = 0.05



def maze_of(name: str):
    return parse(T_JUNCTION) if name == "t-junction" else load(MAZES_DIR / f"{name}.maze")


def pose_off(maze, dx: float, dy: float, dheading: float) -> tuple[float, float, float]:
    x, y = maze.cell_centre(*maze.start)
    return x + dx, y + dy, maze.start_heading + dheading


# (maze, offset from the start tile's centre and heading (m, m, rad) or None: the centre, seed)
CASES = [
    pytest.param("corridor", None, 0, id="corridor-slip"),
    pytest.param("l-turn", None, 0, id="l-turn-slip"),
    pytest.param("corridor", (0.08, 0.08, 0.4), 0, id="corridor-slip-pose-0.08m-0.4rad"),
    pytest.param("t-junction", (-0.06, -0.06, -0.4), 0, id="t-junction-slip-pose-0.06m-0.4rad"),
    pytest.param("corridor", (0.1, 0.1, 0.4), 0, id="corridor-slip-pose-0.1m-0.4rad"),
    pytest.param("l-turn", (0.0, -0.1, -0.4), 0, id="l-turn-slip-pose-0.1m-0.4rad"),
]


@pytest.mark.parametrize("name, offset, seed", CASES)
def test_out_without_a_collision_with_slip_and_off_centre(name, offset, seed):
    maze = maze_of(name)
    pose = None if offset is None else pose_off(maze, *offset)
    r = scenario.run(maze, seed=seed, timeout_s=300, slip=SLIP, start_pose=pose)
    s = r.summary
    last = r.decisions[-1] if r.decisions else None
    assert s["slip"] == SLIP and (pose is None or s["start_pose"] == pytest.approx(list(pose)))
    assert s["exited"], f"{name} {offset}: not out after {s['sim_time_s']:.0f} s; last decision {last}"
    assert s["collisions"] == 0, f"{name} {offset}: {s['collisions']} collisions"
    best, _ = best_and_worst(maze, maze.start, side_of(maze.start_heading))
    assert r.tiles_walked == best.tiles  # not a tile more than the reference explorer's best order


@pytest.mark.parametrize("name, offset", [("corridor", (0.1, 0.1, 0.4)), ("l-turn", (0.0, -0.1, -0.4))])
def test_the_off_centre_poses_stand_up_clear_of_the_walls(name, offset):
    """The off-centre poses above are the brain's to handle: standing up there touches nothing (no
    foot goes further than 0.238 m from the centre, the standard stance's, from the folded legs of
    power-on; sim/standup.py)."""
    maze = maze_of(name)
    sim = Simulator(maze, seed=0, slip=SLIP, start_pose=pose_off(maze, *offset))
    sim.advance(scenario.BOOT_S)
    assert sim.scorer.collisions == 0 and sim.scorer.min_clearance > 0.01


def test_a_pose_the_robot_cannot_stand_up_in_is_refused_with_the_reason():
    """0.20 m towards a wall at a corridor's centre, the middle foot is on it standing up (0.186 m
    to the side on its way out to the stance): the simulator refuses the pose, saying which foot,
    instead of counting a collision that no brain can help. 0.12 m towards it (refused while the
    stand-up spread the feet to 0.29 m) stands up clear."""
    maze = maze_of("corridor")
    with pytest.raises(SimError, match=r"the lm foot standing up .* cannot stand up there without a collision"):
        scenario.run(maze, seed=0, timeout_s=scenario.BOOT_S + 0.5, slip=SLIP, start_pose=pose_off(maze, 0.0, 0.20, 0.0))
    clear = scenario.run(maze, seed=0, timeout_s=scenario.BOOT_S + 0.5, slip=SLIP, start_pose=pose_off(maze, 0.0, 0.12, 0.0))
    assert clear.collisions_at_start == 0


def test_same_seed_same_run_with_slip_and_a_start_pose():
    maze = maze_of("corridor")
    pose = pose_off(maze, 0.05, -0.05, 0.3)
    a = scenario.run(maze, seed=5, timeout_s=12, slip=SLIP, start_pose=pose)
    b = scenario.run(maze, seed=5, timeout_s=12, slip=SLIP, start_pose=pose)
    c = scenario.run(maze, seed=6, timeout_s=12, slip=SLIP, start_pose=pose)
    assert a.summary == b.summary and a.decisions == b.decisions
    assert a.summary["path_length_m"] != c.summary["path_length_m"]  # the slip is seeded
