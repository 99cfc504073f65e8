"""Maze files: the shipped examples (mazes/), the wall segments, shortest paths and refused files."""

import math

import pytest

from hexwire.sim import maze
from hexwire.sim.maze import MAZES_DIR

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
