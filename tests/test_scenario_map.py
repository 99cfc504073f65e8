"""A second run with the saved map (issue 16): `hexwire scenario MAZE --save-map FILE`, then
`--map FILE` from the same start goes straight to the exit, at most 1.05 times the shortest path;
and a bad map file is refused at the start with the file and the reason named."""

import json
from pathlib import Path

import pytest

from hexwire.brain import mapfile
from hexwire.cli import main
from hexwire.maze import MAZES_DIR, parse
from hexwire.sim.mazegen import generate
from hexwire.sim.scenario import harness

pytestmark = pytest.mark.skipif(not (Path(__file__).resolve().parents[1] / "build" / "host" / "libmotor.so").is_file(),
                                reason="firmware host libraries not built (make host-libs)")


def test_a_second_run_with_the_saved_map_walks_the_shortest_path(tmp_path, capsys):
    text = generate(3, 3, seed=5, far_start=True)     # the first run walks 10 tiles, the shortest is 6
    maze_file = tmp_path / "m.maze"
    maze_file.write_text(text)
    mz = parse(text)
    saved = tmp_path / "run1.map.json"
    assert main(["scenario", str(maze_file), "--save-map", str(saved), "--json"]) == 0
    capsys.readouterr()
    doc = json.loads(saved.read_text())
    assert doc["format"] == "hexwire-map" and doc["exits"] and doc["frame"]["start_tile"] == [0, 0]
    second = harness.run(mz, tile_map=mapfile.load(saved), save_map=tmp_path / "run2.map.json")
    assert second.ok
    assert second.tiles_walked <= 1.05 * mz.shortest_path_cells(), (second.tiles_walked, mz.shortest_path_cells())
    assert mapfile.load(tmp_path / "run2.map.json").exits
    # and through the command line
    assert main(["scenario", str(maze_file), "--map", str(saved)]) == 0
    assert f"{mz.shortest_path_cells()} tiles walked" in capsys.readouterr().out


def test_in_a_maze_with_loops_the_second_run_takes_the_shortest_way_the_first_run_walked():
    # the first run walks 18 tiles and never enters the shortcut of the 14-tile way out: the second
    # walks the shortest way through the tiles it has been in, which is all its map can show
    mz = parse(generate(6, 6, seed=1, loops=3, far_start=True))
    first = harness.run(mz, seed=1)
    assert first.ok and first.tiles_walked > mz.shortest_path_cells()
    known = mz.shortest_path_cells(within=first.cells_visited)
    second = harness.run(mz, seed=1, tile_map=first.tile_map)
    assert second.ok and second.tiles_walked == known, (second.tiles_walked, known, mz.shortest_path_cells())


@pytest.mark.parametrize("content,reason", [
    ("{not json", "not JSON"),
    ('{"format": "hexwire-map"}', "not a hexwire map"),
    ('[' * 100000 + ']' * 100000, "not JSON: nested too deep"),
    ('{"format": "hexwire-map", "version": 1, "frame": {"start_tile": [0, 0], "start_facing": "n", "tile_m": NaN}, '
     '"walls": [], "openings": [], "visited": [], "exits": []}', "NaN is not a JSON number"),
])
def test_a_bad_map_file_is_refused_at_the_start_naming_it(tmp_path, capsys, content, reason):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    assert main(["scenario", str(MAZES_DIR / "corridor.maze"), "--map", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and reason in err, err


def test_a_huge_map_file_is_refused_before_it_is_read(tmp_path, capsys):
    huge = tmp_path / "huge.json"
    with open(huge, "wb") as f:
        f.truncate(mapfile.MAX_BYTES + 1)
    assert main(["scenario", str(MAZES_DIR / "corridor.maze"), "--map", str(huge)]) == 2
    assert "too large" in capsys.readouterr().err


def test_save_map_into_a_missing_folder_is_refused_before_the_run(tmp_path, capsys):
    assert main(["scenario", str(MAZES_DIR / "corridor.maze"), "--save-map", str(tmp_path / "no" / "m.json")]) == 2
    assert "--save-map" in capsys.readouterr().err
