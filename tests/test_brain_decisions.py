"""Decision rules, the 3-vote filter, the tile map and the exploration, at tile level: what the robot
would see at each tile centre of a real maze file, fed to the real decision code."""

import pytest

from hexwire.brain.decide import decide
from hexwire.sim.mazegen import generate
from hexwire.brain.perception import OPEN, UNKNOWN, WALL
from hexwire.brain.tilemap import E, N, S, W, TileMap, edge_key, plan, relative
from hexwire.brain.votes import vote
from hexwire import maze as maze_mod
from hexwire.maze import MAZES_DIR

from tile_walker import NOTHING, seen, walk

MAZES = MAZES_DIR


# ---- the 3-vote filter ------------------------------------------------------------------------

def test_three_votes_must_agree():
    h, ok = vote((), "a")
    assert not ok
    h, ok = vote(h, "a")
    assert not ok                          # 2016 acted here
    h, ok = vote(h, "a")
    assert ok and h == ("a", "a", "a")


def test_one_dissent_restarts_the_count():
    h = ()
    results = []
    for c in "aabaaa":
        h, ok = vote(h, c)
        results.append(ok)
    assert results == [False, False, False, False, False, True]


# ---- decision rules at a tile centre ------------------------------------------------------------

def test_corridor_ahead_goes_forward():
    c = decide(TileMap(), (0, 0), N, seen(ahead=OPEN, lidar=1.1), 0)
    assert c.decision == "go_forward" and c.openings == (False, True, False)
    assert c.reason == "ahead is open to an unvisited tile"


def test_only_left_open_turns_left_only_right_turns_right():
    assert decide(TileMap(), (0, 0), N, seen(left=OPEN), 0).decision == "turn_left"
    c = decide(TileMap(), (0, 0), N, seen(right=OPEN), 0)
    assert c.decision == "turn_right" and c.turn == -1


def test_junction_prefers_ahead_then_left():
    assert decide(TileMap(), (0, 0), N, seen(OPEN, OPEN, OPEN, lidar=2.0), 0).decision == "go_forward"
    assert decide(TileMap(), (0, 0), N, seen(OPEN, WALL, OPEN), 0).decision == "turn_left"


def test_dead_end_is_turned_out_of():
    m = TileMap().with_edge((0, 0), N, True).with_visit((0, 0))
    c = decide(m, (0, 1), N, seen(), 0)
    assert (c.decision, c.turn) == ("turn_around", 2)
    assert c.reason == "dead end: walls left, ahead and right"
    assert c.tile_map.edge((0, 1), E) is False and c.tile_map.edge((0, 1), W) is False


def test_visited_opening_is_not_preferred_over_an_unvisited_one():
    m = TileMap().with_visit((0, 1))
    c = decide(m, (0, 0), N, seen(left=OPEN, ahead=OPEN, lidar=1.1), 0)
    assert c.decision == "turn_left" and c.reason == "left is open to an unvisited tile"


def test_goes_back_through_known_tiles_to_the_nearest_frontier():
    # (0,0) -> (0,1) -> (0,2) explored, an unvisited opening east of (0,0); robot at (0,2) facing N
    m = TileMap()
    for t in ((0, 0), (0, 1)):
        m = m.with_visit(t).with_edge(t, N, True).with_edge(t, W, False)
    m = m.with_edge((0, 0), E, True).with_edge((0, 0), S, False).with_edge((0, 1), E, False)
    c = decide(m, (0, 2), N, seen(), 0)
    assert c.decision == "turn_around"       # the dead-end rule
    c = decide(c.tile_map, (0, 2), S, seen(ahead=OPEN, lidar=1.1, left=WALL, right=WALL), 0)
    assert c.decision == "go_forward"
    assert c.reason == "back towards tile (0, 0), open to unvisited (1, 0)"


def test_explored_maze_without_exit_stops():
    c = decide(TileMap(), (0, 0), N, seen(), 0)
    assert c.decision == "turn_around"       # all but the back seen: it still looks
    m = c.tile_map.with_edge((0, 0), S, False)
    assert plan(m, (0, 0), S).kind == "none"
    c = decide(m, (0, 0), S, seen(), 0)
    assert c.decision == "stop" and "no way out" in c.reason


def test_leaving_the_maze_needs_two_empty_tiles():
    assert decide(TileMap(), (0, 0), N, NOTHING, 0).decision == "go_forward"
    c = decide(TileMap(), (0, 1), N, NOTHING, 1)
    assert c.decision == "exited"


def test_obstacle_counts_as_a_wall_ahead():
    c = decide(TileMap(), (0, 0), N, seen(left=OPEN, ahead=OPEN, lidar=1.1, obstacle=True), 0)
    assert c.decision == "turn_left" and c.reason.startswith("ground ahead too high to step over")
    assert c.tile_map.edge((0, 0), N) is False


def test_ahead_that_cannot_be_told_is_taken_as_a_wall():
    c = decide(TileMap(), (0, 0), N, seen(left=OPEN, ahead=UNKNOWN, lidar=None), 0)
    assert c.tile_map.edge((0, 0), N) is False and c.openings[1] is None


def test_unknown_side_is_not_taken_as_open_or_wall():
    c = decide(TileMap(), (0, 0), N, seen(left=UNKNOWN, ahead=WALL, right=WALL), 0)
    assert c.tile_map.edge((0, 0), W) is None
    assert c.decision == "turn_left" and c.reason.startswith("look at the unseen w edge")


def test_tile_map_edges_are_shared_and_immutable():
    m0 = TileMap()
    m1 = m0.with_edge((2, 3), E, True)
    assert m1.edge((3, 3), W) is True and m0.edge((2, 3), E) is None
    assert edge_key((0, 0), N) == edge_key((0, 1), S)
    m2 = m1.with_visit((2, 3)).with_visit((2, 3))
    assert m2.visited == {(2, 3): 2} and m1.visited == {}
    assert m2.as_dict() == {"walls": [], "openings": [[2, 3, "e"]], "visited": [[2, 3, 2]]}
    assert relative(N, 1) == W and relative(N, -1) == E and relative(E, 2) == W


# ---- exploration of whole mazes -----------------------------------------------------------------

def explore(text):
    """Walk a maze tile by tile on the brain's decisions (tests/tile_walker.py); return (exited,
    one-tile walks, quarter turns)."""
    w = walk(maze_mod.parse(text))
    return w.exited, w.steps, w.turns


@pytest.mark.parametrize("name", sorted(p.name for p in MAZES.glob("*.maze")))
def test_every_shipped_maze_is_left(name):
    """Exploration alone; the closed loop through the simulator is test_brain_scenario.py."""
    exited, walked, _ = explore((MAZES / name).read_text())
    assert exited
    mz = maze_mod.load(MAZES / name)
    assert walked >= mz.shortest_path_cells() + 2


@pytest.mark.parametrize("size", [(2, 2), (3, 4), (5, 5), (6, 6)])
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("loops", [0, 4])
@pytest.mark.parametrize("far", [False, True])
def test_generated_mazes_are_left_loops_included(size, seed, loops, far):
    exited, walked, turns = explore(generate(*size, seed=seed, loops=loops, far_start=far))
    assert exited
    assert walked <= 4 * size[0] * size[1] + 4     # each tile is entered a bounded number of times


def test_generator_far_start_is_furthest_from_the_exit():
    mz = maze_mod.parse(generate(5, 5, seed=2, far_start=True))
    near = maze_mod.parse(generate(5, 5, seed=2))
    assert mz.shortest_path_cells() >= near.shortest_path_cells()
    assert mz.shortest_path_cells() == 18


def test_generator_refuses_an_empty_maze():
    with pytest.raises(ValueError, match="rows and cols must be at least 1"):
        generate(0, 3, seed=1)
