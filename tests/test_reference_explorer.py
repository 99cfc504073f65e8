"""The reference explorer of issue 16 (tests/reference_explorer.py): nearest frontier on the tile
graph, knowing only the walls of the tiles stood on. Exact walks worked out by hand."""

import math

import pytest
from reference_explorer import DEFAULT_ORDER, ORDERS, best_and_worst, explore, quarter_turns, side_of

from hexwire.maze import MAZES_DIR, load, parse
from hexwire.sim.mazegen import generate

# A T: the start below the stem facing north; the exit is the west end of the bar, the east end a dead end.
T_JUNCTION = """\
+--+--+--+
         |
+--+  +--+
|  |^ |  |
+--+--+--+
"""

# A 2x2 loop: from the start (north-west, facing north) east or south, both two tiles from the
# exit gap on the south-east tile's east side.
LOOP = """\
+--+--+
|^    |
+  +  +
|      
+--+--+
"""

# The start in a closed box, the exit elsewhere.
BOXED = """\
+--+--+
|^ |   
+--+--+
"""


def test_t_junction_left_first_goes_straight_out():
    w = explore(parse(T_JUNCTION), (1, 1), "n", ("ahead", "left", "right", "back"))
    assert (w.exited, w.tiles, w.turns) == (True, 2, 1)
    assert w.path == ((1, 1), (0, 1), (0, 0))


def test_t_junction_right_first_visits_the_dead_end_and_turns_around():
    w = explore(parse(T_JUNCTION), (1, 1), "n", ("ahead", "right", "left", "back"))
    assert (w.exited, w.tiles, w.turns) == (True, 4, 3)
    assert w.path == ((1, 1), (0, 1), (0, 2), (0, 1), (0, 0))


def test_t_junction_best_and_worst_over_every_order():
    best, worst = best_and_worst(parse(T_JUNCTION), (1, 1), "n")
    assert (best.tiles, best.turns, worst.tiles, worst.turns) == (2, 1, 4, 3)


def test_loop_the_order_changes_the_turns_not_the_tiles():
    maze = parse(LOOP)
    right = explore(maze, (0, 0), "n", ("ahead", "left", "right", "back"))
    assert (right.tiles, right.turns, right.path) == (2, 2, ((0, 0), (0, 1), (1, 1)))
    back = explore(maze, (0, 0), "n", ("back", "ahead", "left", "right"))
    assert (back.tiles, back.turns, back.path) == (2, 3, ((0, 0), (1, 0), (1, 1)))


def test_standing_on_an_exit_tile_walks_nothing():
    w = explore(parse(LOOP), (1, 1), "w")
    assert (w.exited, w.tiles, w.turns, w.path) == (True, 0, 0, ((1, 1),))


def test_no_reachable_exit_is_said_so():
    w = explore(parse(BOXED), (0, 0), "n")
    assert (w.exited, w.tiles, w.turns) == (False, 0, 0)


def test_corridor_three_tiles_straight_whatever_the_order():
    maze = load(MAZES_DIR / "corridor.maze")
    for order in ORDERS:
        w = explore(maze, maze.start, side_of(maze.start_heading), order)
        assert (w.exited, w.tiles, w.turns) == (True, 3, 0)


def test_l_turn_ahead_first_four_tiles_left_first_ten():
    """Ahead at (1,2): on to (1,3), left up to the exit (0,3). Left first: up to (0,2), west to the
    dead end (0,0), back the four tiles to (1,3) and up."""
    maze = load(MAZES_DIR / "l-turn.maze")
    assert (maze.start, side_of(maze.start_heading)) == ((1, 0), "e")
    ahead = explore(maze, maze.start, "e", DEFAULT_ORDER)
    assert (ahead.tiles, ahead.turns) == (4, 1)
    left = explore(maze, maze.start, "e", ("left", "ahead", "right", "back"))
    assert (left.tiles, left.turns) == (10, 7)
    assert left.path == ((1, 0), (1, 1), (1, 2), (0, 2), (0, 1), (0, 0), (0, 1), (0, 2), (1, 2), (1, 3), (0, 3))
    best, worst = best_and_worst(maze, maze.start, "e")
    assert (best.tiles, worst.tiles) == (4, 10)


def test_training_left_first_13_tiles_ahead_first_25():
    """From (2,0) facing south: at (3,1) left (north) leads up the west side to the top corridor
    and out in 13 tiles (with the dead end (0,0) on the way); ahead (east) first explores the whole
    south-east part, down to the dead end (3,3), and comes all the way back: 25."""
    maze = load(MAZES_DIR / "training.maze")
    assert (maze.start, side_of(maze.start_heading)) == ((2, 0), "s")
    ahead = explore(maze, maze.start, "s", DEFAULT_ORDER)
    assert (ahead.exited, ahead.tiles, ahead.turns) == (True, 25, 18)
    left = explore(maze, maze.start, "s", ("left", "ahead", "right", "back"))
    assert (left.exited, left.tiles, left.turns) == (True, 13, 10)
    assert left.path[:7] == ((2, 0), (3, 0), (3, 1), (2, 1), (1, 1), (1, 0), (0, 0))
    best, worst = best_and_worst(maze, maze.start, "s")
    assert (best.tiles, best.turns, worst.tiles, worst.turns) == (13, 10, 25, 18)
    assert maze.shortest_path_cells() == 9 < best.tiles


def test_never_fewer_tiles_than_the_shortest_path_on_generated_mazes():
    for seed in range(6):
        for loops in (0, 3):
            maze = parse(generate(5, 5, seed=seed, loops=loops, far_start=True))
            best, worst = best_and_worst(maze, maze.start, side_of(maze.start_heading))
            assert best.exited and worst.exited
            assert maze.shortest_path_cells() <= best.tiles <= worst.tiles


def test_headings_and_turns():
    assert [side_of(a) for a in (0.0, math.pi / 2, math.pi, -math.pi / 2, 0.4, -0.4, math.pi / 2 + 0.4)] == \
        ["e", "n", "w", "s", "e", "e", "n"]
    assert [quarter_turns("n", b) for b in "nesw"] == [0, 1, 2, 1]


def test_bad_arguments_are_refused():
    maze = parse(LOOP)
    with pytest.raises(ValueError, match="heading 'x'"):
        explore(maze, (0, 0), "x")
    with pytest.raises(ValueError, match="order"):
        explore(maze, (0, 0), "n", ("ahead", "ahead", "left", "right"))
    with pytest.raises(ValueError, match="start"):
        explore(maze, (2, 0), "n")
