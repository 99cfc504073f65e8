"""Maze files: the shipped examples (mazes/), the wall segments, shortest paths and refused files."""

import math

import pytest

from hexwire import maze
from hexwire.maze import MAZES_DIR

MAZES = MAZES_DIR


@pytest.mark.parametrize("name, rows, cols, start, heading, exits, optimal", [
    ("corridor", 1, 4, (0, 0), 0.0, [maze.Exit(0, 3, "e")], 2.8),
    ("l-turn", 2, 4, (1, 0), 0.0, [maze.Exit(0, 3, "n")], 3.6),
    ("training", 4, 5, (2, 0), -math.pi / 2, [maze.Exit(1, 4, "e")], 7.6),
])
def test_shipped_mazes(name, rows, cols, start, heading, exits, optimal):
    m = maze.load(MAZES / f"{name}.maze")
    assert (m.name, m.tile, m.rows, m.cols) == (name, 0.8, rows, cols)
    assert m.start == start and m.start_heading == pytest.approx(heading)
    assert m.exits == exits
    assert m.optimal_path_m() == pytest.approx(optimal)


def test_corridor_walls_are_merged_segments():
    m = maze.load(MAZES / "corridor.maze")
    assert sorted(m.segments) == sorted([(0.0, 0.8, 3.2, 0.8), (0.0, 0.0, 3.2, 0.0), (0.0, 0.8, 0.0, 0.0)])
    assert m.cell_centre(0, 0) == pytest.approx((0.4, 0.4))
    assert m.cell_at(3.1, 0.1) == (0, 3) and m.cell_at(3.3, 0.4) is None


def test_l_turn_geometry_and_centre_lines():
    m = maze.load(MAZES / "l-turn.maze")
    # the north row is row 0: its cells have y in [0.8, 1.6]
    assert m.cell_centre(0, 3) == pytest.approx((2.8, 1.2))
    assert m.has_wall(1, 1, "n") and not m.has_wall(1, 3, "n") and m.has_wall(0, 2, "e")
    # the turn cell (1, 3): centre lines west and north
    lines = m.centre_lines(1, 3)
    assert sorted(lines) == [pytest.approx((2.8, 0.4, 2.4, 0.4)), pytest.approx((2.8, 0.4, 2.8, 0.8))]


def test_shortest_path_within_the_cells_given():
    m = maze.load(MAZES / "training.maze")
    everything = {(r, c) for r in range(m.rows) for c in range(m.cols)}
    assert m.shortest_path_cells(within=everything) == m.shortest_path_cells()
    assert m.shortest_path_cells(within={m.start}) is None   # the exit cell is not among them


def test_tile_header_scales_everything():
    m = maze.parse("# tile: 0.5\n# name: tiny\n+--+--+\n|<    \n+--+--+\n", "tiny.maze")
    assert (m.name, m.tile, m.width, m.height) == ("tiny", 0.5, 1.0, 0.5)
    assert m.start_heading == pytest.approx(math.pi)
    assert m.optimal_path_m() == pytest.approx(0.75)


def test_unreachable_exit_has_no_optimal_path():
    m = maze.parse("+--+--+\n|> |   \n+--+--+\n")
    assert m.optimal_path_m() is None


@pytest.mark.parametrize("text, line, column, words", [
    ("# tile: wide\n+--+\n|> |\n+  +\n", 1, 9, "not a number"),
    ("# tile: -1\n+--+\n|> |\n+  +\n", 1, 9, "positive"),
    ("+--+\n|> |\n+-+ \n", 3, 2, "'--' (wall) or '  '"),
    ("+--+\n|>x \n+--+\n", 2, 3, "unexpected 'x'"),
    ("+--+--+\n|> |< \n+--+--+\n", 2, 5, "second start marker"),
    ("+--+\n|  |\n+  +\n", 1, 0, "no start"),
    ("+--+\n|> |\n+--+\n", 1, 0, "no exit"),
    ("+--+\n|>  \n+--+\n|   \n", 4, 0, "must end with a wall row"),
    ("+--+\n|>  \n+--+--+\n", 3, 5, "wider than the first wall row"),
    ("+--\n|>  \n+--+\n", 1, 3, "3n+1"),
    ("+--+\n|>\t \n+--+\n", 2, 3, "tab"),
    ("+--+\n*>  \n+--+\n", 2, 1, "expected '|'"),
    ("+--+\n|>  \n\n+--+\n", 3, 0, "blank line"),
    ("+--+\n|>  \n# late\n+--+\n", 3, 1, "'#' line inside the grid"),
    ("# only a header\n", 2, 0, "no grid"),
    # bars: only in a straight corridor cell, not the start; a height within the body's clearance
    ("+--+--+\n|>  ==|\n+--+  +\n|      \n+--+--+\n", 2, 5, "row 1, column 2: a bar needs a straight corridor cell"),
    ("+--+--+\n|> |= |\n+--+  +\n|      \n+--+--+\n", 2, 5, "this one is open on s"),
    ("+--+--+--+\n|=>      \n+--+--+--+\n", 2, 2, "the start cell cannot hold a bar"),
    ("# obstacle_h: tall\n+--+\n|>  \n+--+\n", 1, 15, "not a number"),
    ("# obstacle_h: 0.3\n+--+\n|>  \n+--+\n", 1, 15, "at most 0.1"),
    ("# obstacle_h: nan\n+--+\n|>  \n+--+\n", 1, 15, "above 0"),
    ("# obstacle_h: -0.01\n+--+\n|>  \n+--+\n", 1, 15, "above 0"),
])
def test_bad_maze_files_name_line_column_and_reason(text, line, column, words):
    with pytest.raises(maze.MazeError) as err:
        maze.parse(text, "bad.maze")
    e = err.value
    assert (e.line, e.column) == (line, column), str(e)
    assert words in e.reason
    assert str(e).startswith(f"bad.maze:{line}")


def test_missing_file(tmp_path):
    with pytest.raises(maze.MazeError, match="no such file"):
        maze.load(tmp_path / "none.maze")


def test_crlf_and_short_lines(tmp_path):
    p = tmp_path / "c.maze"
    p.write_bytes(b"# name: crlf\r\n+--+--+\r\n|>\r\n+--+--+\r\n")
    m = maze.load(p)
    assert m.name == "crlf" and m.exits == [maze.Exit(0, 1, "e")]
    assert not m.has_wall(0, 0, "e")


BARRED = """# obstacle_h: 0.05
+--+--+--+--+
|>     ==    
+--+--+--+--+
"""


def test_a_bar_lies_across_its_corridor_cell_wall_to_wall_its_depth_along_the_corridor():
    m = maze.parse(BARRED, "b.maze")
    assert m.obstacle_h == 0.05 and len(m.bars) == 1
    b = m.bars[0]
    cx, cy = m.cell_centre(0, 2)
    assert (b.row, b.col, b.along, b.height) == (0, 2, "ew", 0.05)
    assert (b.x0, b.x1) == pytest.approx((cx - maze.OBSTACLE_DEPTH / 2, cx + maze.OBSTACLE_DEPTH / 2))
    assert (b.y0, b.y1) == pytest.approx((0.0, m.tile))  # wall to wall
    assert m.bar_at(cx, cy) is b and m.bar_at(cx + 0.2, cy) is None
    ns = maze.parse("+--+  +\n|> |= |\n+  +  +\n|     |\n+--+--+\n".replace("|> |= |", "|> |==|"), "ns.maze")
    assert [(b.along, round(b.x1 - b.x0, 3), round(b.y1 - b.y0, 3)) for b in ns.bars] == [("ns", 0.8, 0.1)]
    assert maze.parse(BARRED.replace("# obstacle_h: 0.05\n", "")).obstacle_h == maze.OBSTACLE_H  # the default


def test_the_generator_puts_bars_in_straight_corridors_only_and_changes_nothing_else():
    from hexwire.sim.mazegen import generate
    for seed in range(6):
        plain, barred = generate(6, 6, seed, loops=2), generate(6, 6, seed, loops=2, bars=4, obstacle_h=0.05)
        a, b = maze.parse(plain), maze.parse(barred)
        assert a.walls == b.walls and a.start == b.start and a.exits == b.exits and not a.bars
        assert 1 <= len(b.bars) <= 4 and b.obstacle_h == 0.05 and f"-b{len(b.bars)}" in b.name
        for bar in b.bars:
            assert set(b.open_sides(bar.row, bar.col)) in ({"n", "s"}, {"w", "e"}) and (bar.row, bar.col) != b.start
    assert generate(4, 4, 1, bars=3) == generate(4, 4, 1, bars=3)  # seeded
