"""The planner (brain/tilemap.py `plan`, brain/decide.py `decide`) on hand-made maps, and walked
on the tile graph of generated mazes against the reference explorer (tests/reference_explorer.py)
and on a second run with the map of the first (tests/tile_walker.py: the brain's decisions with
perfect sensors, no simulator)."""

from dataclasses import replace

import pytest

from hexwire.brain import mapfile
from hexwire.brain.decide import decide, lidar_run
from hexwire.brain.perception import OPEN, Geometry
from hexwire.brain.tilemap import E, N, S, W, TileMap, depth, on_ray, plan
from hexwire.maze import parse
from hexwire.sim.mazegen import generate

import reference_explorer as ref
from tile_walker import NOTHING, seen, walk

GEO = Geometry.from_schemas()


def corridor(length: int, exit_north: bool = False) -> TileMap:
    """Tiles (0, 0)..(0, length - 1) visited, walls east and west, the south end a wall."""
    m = TileMap().with_edge((0, 0), S, False)
    for y in range(length):
        m = m.with_visit((0, y)).with_edge((0, y), E, False).with_edge((0, y), W, False)
        if y < length - 1:
            m = m.with_edge((0, y), N, True)
    return m.with_exit((0, length - 1), N) if exit_north else m


# ---- what the LIDAR settles ----------------------------------------------------------------------

def test_a_lidar_reading_of_k_tiles_settles_k_open_edges_and_a_wall():
    assert lidar_run(seen(ahead=OPEN, lidar=0.3 + 0.8 * 3), GEO) == 3
    assert lidar_run(seen(ahead=OPEN, lidar=0.3 + 0.8 * 3 + 0.35), GEO) is None   # not a tile boundary
    c = decide(TileMap(), (0, 0), N, seen(ahead=OPEN, lidar=0.3 + 0.8 * 3), 0)
    m = c.tile_map
    assert [m.edge((0, y), N) for y in range(4)] == [True, True, True, False]
    assert m.edge((1, 2), W) is None                   # nothing beside the far tiles


def test_what_was_seen_from_close_by_is_not_overwritten_from_afar():
    m = TileMap().with_edge((0, 2), N, True)
    c = decide(m, (0, 0), N, seen(ahead=OPEN, lidar=0.3 + 0.8 * 2), 0)
    assert c.tile_map.edge((0, 2), N) is True


def test_no_lidar_reading_with_walls_beside_is_an_exit_straight_ahead():
    c = decide(TileMap(), (0, 0), N, seen(left=OPEN, ahead=OPEN, lidar=None), 0)
    assert c.tile_map.exits == {((0, 0), N)}
    assert (c.decision, c.reason) == ("go_forward", "the way out is straight ahead")
    assert c.tile_map.exit_at((0, 3), N) and not c.tile_map.exit_at((0, -1), N) and not c.tile_map.exit_at((1, 1), N)


def test_yawed_no_reading_and_a_far_reading_are_not_trusted():
    yawed = lambda **kw: replace(seen(**kw), heading_rad=0.3)
    c = decide(TileMap(), (0, 0), N, yawed(ahead=OPEN, lidar=None), 0)
    assert c.tile_map.exits == frozenset() and c.tile_map.edge((0, 0), N) is True
    c = decide(TileMap(), (0, 0), N, yawed(ahead=OPEN, lidar=0.3 + 0.8 * 3), 0)
    assert c.tile_map.edge((0, 1), N) is None


def test_a_wall_seen_across_an_exit_ray_forgets_it():
    m = TileMap().with_exit((0, 0), N)
    assert decide(m.with_visit((0, 0)), (0, 2), N, seen(), 0).tile_map.exits == frozenset()
    assert m.with_edge((0, 4), N, False).exits == frozenset()
    assert m.with_edge((0, 4), E, False).exits == m.exits        # beside the line, not across it
    assert m.with_edge((0, 0), S, False).exits == m.exits        # behind its origin


def test_a_tile_that_sees_nothing_makes_straight_on_an_exit():
    c = decide(corridor(2), (0, 1), N, NOTHING, 0)
    assert c.decision == "go_forward" and ((0, 1), N) in c.tile_map.exits
    assert decide(c.tile_map, (0, 2), N, NOTHING, 1).decision == "exited"


def test_on_ray():
    assert on_ray(((2, 3), E), (5, 3)) and on_ray(((2, 3), E), (2, 3))
    assert not on_ray(((2, 3), E), (1, 3)) and not on_ray(((2, 3), E), (5, 4))


# ---- choosing the goal -------------------------------------------------------------------------

def test_a_known_exit_goes_first_by_the_shortest_way():
    # a corridor of 4 with an exit at its north end, and an unvisited opening west of (0, 1)
    m = corridor(4, exit_north=True).with_edge((0, 1), W, True)
    p = plan(m, (0, 1), N)
    assert (p.kind, p.turn, p.goal, p.goal_dir, p.cost) == ("exit", 0, (0, 3), N, 2.0)
    p = plan(m, (0, 2), S)
    assert (p.kind, p.turn) == ("exit", 2)


def test_the_start_tiles_unseen_back_is_not_walked_back_to():
    m = TileMap().with_visit((0, 0)).with_edge((0, 0), N, True).with_edge((0, 0), E, False) \
        .with_edge((0, 0), W, False)
    m = m.with_visit((0, 1)).with_edge((0, 1), E, True).with_edge((0, 1), W, False).with_edge((0, 1), N, False)
    p = plan(m, (0, 1), N)
    assert (p.kind, p.turn) == ("unvisited", -1)         # east, not back to look south of (0, 0)


def test_with_nothing_else_left_the_unseen_edge_is_looked_at():
    m = corridor(3).with_edge((0, 2), N, False)
    m = TileMap(dict((k, v) for k, v in m.edges.items() if k != ((0, -1), (0, 0))), m.visited)
    p = plan(m, (0, 2), S)
    assert (p.kind, p.goal, p.goal_dir, p.turn) == ("unseen", (0, 0), S, 0)


def test_a_frontier_on_the_edge_of_what_is_known_goes_before_one_inside_it():
    # a 5x5 block visited and open inside but for its middle (2, 2), open into it from (2, 1) only;
    # and an opening west of (0, 1), on the block's edge
    block = [(x, y) for x in range(5) for y in range(5) if (x, y) != (2, 2)]
    m = TileMap()
    for t in block:
        m = m.with_visit(t)
        for d, nb in ((N, (t[0], t[1] + 1)), (E, (t[0] + 1, t[1]))):
            if nb in block:
                m = m.with_edge(t, d, True)
            elif nb == (2, 2):
                m = m.with_edge(t, d, t == (2, 1))
    m = m.with_edge((2, 2), E, False).with_edge((2, 2), N, False).with_edge((0, 1), W, True)
    assert depth(m.extent(), (2, 2)) == 2 and depth(m.extent(), (-1, 1)) == 0
    p = plan(m, (2, 1), N)
    assert (p.kind, p.goal, p.goal_dir, p.turn) == ("unvisited", (0, 1), W, 1)
    assert plan(m.with_edge((0, 1), W, False), (2, 1), N).goal == (2, 1)     # then the middle


def test_exploration_without_exit_ends_in_stop():
    m = corridor(2).with_edge((0, 1), N, False)
    assert plan(m, (0, 1), S).kind == "none"
    c = decide(m, (0, 1), N, seen(), 0)
    assert c.decision == "stop" and "no way out" in c.reason


# ---- whole mazes on the tile graph ---------------------------------------------------------------

SET = [(n, seed, loops) for n in (3, 4, 5, 6) for seed in range(4) for loops in (0, 3)]


def _maze(n, seed, loops):
    return parse(generate(n, n, seed=seed, loops=loops, far_start=True))


def test_the_planner_walks_fewer_tiles_than_the_reference_explorer():
    """Over 32 small generated mazes, perfect and with loops: the brain's total of tiles walked is
    at most the reference explorer's with its default order (ahead, left, right, back), which the
    brain's old ahead-first rule matched."""
    brain = reference = 0
    for n, seed, loops in SET:
        mz = _maze(n, seed, loops)
        w = walk(mz)
        assert w.exited, (n, seed, loops)
        brain += w.tiles
        reference += ref.explore(mz, mz.start, ref.side_of(mz.start_heading)).tiles
    assert brain <= reference, (brain, reference)


@pytest.mark.parametrize("n,seed", [(4, 0), (5, 1), (6, 2), (8, 0), (8, 1)])
def test_a_second_run_with_the_saved_map_takes_the_shortest_path(tmp_path, n, seed):
    mz = _maze(n, seed, 0)
    first = walk(mz)
    mapfile.save(tmp_path / "m.json", first.tile_map, 0.8, maze=mz.name)
    second = walk(mz, mapfile.load(tmp_path / "m.json"))
    assert second.exited and second.tiles == mz.shortest_path_cells()
    assert all(reason.startswith(("towards the way out", "the way out", "no wall")) or d == "exited"
               for d, reason in second.decisions)
