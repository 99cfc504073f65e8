"""brain/mapfile.py: the map on disk (schemas/map.schema.json), read back as it was written, and
every kind of bad file refused with the file and the reason named."""

import json

import pytest

from hexwire.brain import mapfile
from hexwire.brain.mapfile import MapFileError
from hexwire.brain.tilemap import E, N, W, TileMap
from hexwire.cli import main


def sample() -> TileMap:
    return (TileMap().with_visit((0, 0)).with_visit((0, 0)).with_edge((0, 0), N, True).with_edge((0, 0), E, False)
            .with_visit((0, 1)).with_edge((0, 1), W, True).with_exit((0, 1), W))


def good_doc() -> dict:
    return mapfile.to_json(sample(), 0.8, maze="m")


def test_a_saved_map_reads_back_as_it_was(tmp_path):
    path = tmp_path / "m.json"
    mapfile.save(path, sample(), 0.8, maze="m")
    m = mapfile.load(path)
    assert m == sample()
    doc = json.loads(path.read_text())
    assert doc["version"] == 1 and doc["frame"] == {"start_tile": [0, 0], "start_facing": "n", "tile_m": 0.8}
    assert doc["exits"] == [[0, 1, "w"]] and doc["visited"] == [[0, 0, 2], [0, 1, 1]]
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]      # no temporary file left


def test_saving_replaces_the_file_whole(tmp_path):
    path = tmp_path / "m.json"
    path.write_text("old")
    mapfile.save(path, TileMap(), 0.8)
    assert mapfile.load(path) == TileMap()


@pytest.mark.parametrize("change,reason", [
    ({"version": 2}, "at version"),
    ({"format": "other"}, "at format"),
    ({"walls": [[0, 0, "s"]]}, "at walls/0/2"),
    ({"walls": [[0, 0, "n"]]}, "is both a wall and an opening"),
    ({"visited": [[0, 0, 0]]}, "at visited/0/2"),
    ({"exits": [[0, 0, "e"]]}, "goes through a wall"),
    ({"frame": {"start_tile": [1, 0], "start_facing": "n", "tile_m": 0.8}}, "at frame/start_tile"),
    ({"extra": 1}, "(top)"),
])
def test_a_wrong_document_is_refused_with_where(tmp_path, change, reason):
    path = tmp_path / "m.json"
    path.write_text(json.dumps({**good_doc(), **change}))
    with pytest.raises(MapFileError) as info:
        mapfile.load(path)
    assert str(path) in str(info.value) and reason in str(info.value), str(info.value)


@pytest.mark.parametrize("raw,reason", [
    (b"\xff\xfe", "not UTF-8"),
    (b"", "not JSON"),
    (b'{"a": Infinity}', "Infinity is not a JSON number"),
    (b'{"a": 1e400}', "too large for a number"),
    (b"[" * 50000 + b"]" * 50000, "nested too deep"),
])
def test_a_file_that_is_not_json_is_refused(tmp_path, raw, reason):
    path = tmp_path / "m.json"
    path.write_bytes(raw)
    with pytest.raises(MapFileError, match=reason):
        mapfile.load(path)


def test_a_missing_file_and_an_unwritable_place_are_named(tmp_path):
    with pytest.raises(MapFileError, match="map file .*nope.json: No such file"):
        mapfile.load(tmp_path / "nope.json")
    with pytest.raises(MapFileError, match="cannot write"):
        mapfile.save(tmp_path / "no" / "m.json", TileMap(), 0.8)


def test_hexwire_brain_refuses_a_bad_map_before_it_starts(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "hexwire-map", "version": 1}')
    assert main(["brain", "--map", str(bad), "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert f"hexwire brain: map file {bad}: not a hexwire map" in err
    assert main(["brain", "--save-map", str(tmp_path / "no" / "m.json"), "--duration", "0.1"]) == 2
    assert "--save-map" in capsys.readouterr().err
