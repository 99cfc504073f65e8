"""Scenario: the simulator (both firmwares in the loop), the edge logic and the brain in one process
on the simulated clock. The robot must leave each maze without a collision.

The default set covers every shipped maze (mazes/) and generated perfect mazes up to 6x6 over several seeds
(about three minutes); HEXWIRE_SCENARIO_FULL=1 adds more seeds and braided mazes with loops;
bench/bench_brain.py prints the figures."""

import os
from pathlib import Path

import pytest

from hexwire import schemas
from hexwire.sim.scenario import harness as scenario
from hexwire.sim.mazegen import generate
from hexwire.maze import MAZES_DIR, load, parse
from test_golden import MAZES as GOLDEN

MAZES = MAZES_DIR
FULL = os.environ.get("HEXWIRE_SCENARIO_FULL") == "1"
LEG_CLEARANCE_M = float(schemas.robot()["motor"]["gait"]["leg_clearance"])

pytestmark = pytest.mark.skipif(not (Path(__file__).resolve().parents[1] / "build" / "host" / "libmotor.so").is_file(),
                                reason="firmware host libraries not built (make host-libs)")


def check(maze, seed, **kw):
    r = scenario.run(maze, seed=seed, timeout_s=1500, **kw)
    s = r.summary
    last = r.decisions[-1] if r.decisions else None
    assert s["exited"], f"{s['maze']} seed {seed}: not out after {s['sim_time_s']:.0f} s; last decision {last}"
    assert s["collisions"] == 0, f"{s['maze']} seed {seed}: {s['collisions']} collisions"
    assert s["obstacle_contacts"] == 0, f"{s['maze']} seed {seed}: {s['obstacle_contacts']} feet ran into a bar"
    assert s["min_leg_clearance_m"] >= LEG_CLEARANCE_M, \
        f"{s['maze']} seed {seed}: the legs {s['min_leg_clearance_pair']} came {s['min_leg_clearance_m']:.3f} m close"
    assert r.ok
    return r


# seed 0 of corridor and l-turn is their golden run (tests/test_golden.py re-records it and requires
# the exit without a collision), so those take another seed here; training and corridor-bar are
# checked by their golden runs alone (training's other seeds take longer); bars is training with
# two bars
SHIPPED = [("corridor", 1), ("l-turn", 1), ("bars", 0)]
if FULL:
    SHIPPED += [("corridor", 0), ("l-turn", 0), ("training", 1), ("training", 2), ("l-turn", 2), ("corridor", 2)]


@pytest.mark.parametrize("name,seed", SHIPPED)
def test_shipped_maze_is_left_without_collision(name, seed):
    r = check(load(MAZES / f"{name}.maze"), seed)
    assert r.summary["path_length_m"] >= r.summary["optimal_path_m"] - 0.4
    assert r.summary["rms_center_offset_m"] < 0.05


def test_every_shipped_maze_is_in_the_set():
    """Here, or a golden run (tests/test_golden.py re-records those and requires the exit)."""
    shipped = {p.stem for p in MAZES.glob("*.maze")}
    assert shipped and shipped <= {n for n, _ in SHIPPED} | set(GOLDEN)


GENERATED = [(3, 3, 0, 4), (4, 4, 0, 1), (5, 5, 0, 2), (6, 6, 0, 1), (6, 6, 0, 3)]
if FULL:
    GENERATED += [(2, 4, 0, 7), (6, 6, 4, 1), (6, 6, 4, 3)]


@pytest.mark.parametrize("rows,cols,loops,maze_seed", GENERATED)
def test_generated_maze_is_left_without_collision(rows, cols, loops, maze_seed):
    """Perfect mazes (loops 0) and braided ones, the start in a cell furthest from the exit."""
    maze = parse(generate(rows, cols, seed=maze_seed, loops=loops, far_start=True))
    r = check(maze, seed=maze_seed)
    assert r.summary["path_length_m"] >= r.summary["optimal_path_m"] - 0.4


def test_at_the_edge_default_poll_rate_too():
    """As fast as the bus allows (about 225 sensor frames a second): the brain does not depend on it."""
    check(load(MAZES / "corridor.maze"), 3, sensor_hz=0)


def test_same_seed_same_run():
    a = scenario.run(load(MAZES / "corridor.maze"), seed=5, timeout_s=12)
    b = scenario.run(load(MAZES / "corridor.maze"), seed=5, timeout_s=12)
    assert a.summary == b.summary and a.decisions == b.decisions
