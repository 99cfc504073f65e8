"""schemas/ itself: the JSON Schemas, the key table, the robot constants and message validation."""

import copy
import functools
import json
import math

import jsonschema
import pytest

from hexwire import payload, schemas
from hexwire.schemas import MessageError, validate

KEYS = schemas.load("keys.json")["keys"]
SCHEMA_NAMES = sorted(k["schema"].split("/")[1].removesuffix(".schema.json") for k in KEYS if k["schema"])


def test_every_schema_file_is_in_the_key_table_and_valid():
    files = sorted(p.name.removesuffix(".schema.json") for p in (schemas.schemas_dir() / "zenoh").glob("*.schema.json"))
    assert files == SCHEMA_NAMES
    for name in SCHEMA_NAMES:
        s = schemas.load(f"zenoh/{name}.schema.json")
        jsonschema.Draft202012Validator.check_schema(s)
        assert {"stamp_ns", "seq"} <= set(s["required"]), name


def test_key_table_matches_design():
    keys = {k["name"]: k["key"] for k in KEYS}
    assert schemas.key("sensor_ranges") == "hex/hex1/sensor/ranges"
    assert schemas.key("sensor_ground") == "hex/hex1/sensor/ground"
    assert schemas.key("spi_frame", "hex-2", unit="motor") == "hex/hex-2/spi/motor/frame"
    assert keys["alive"] == "hex/{robot}/alive/{role}/{id}"
    with pytest.raises(ValueError, match="robot id"):
        schemas.key("cmd_walk", "Hex_1")


GOOD = {
    "cmd_walk": {"stamp_ns": 5, "seq": 1, "x": 1.0, "y": 0.0, "rotation": -0.5, "source": "console"},
    "sensor_ranges": {"stamp_ns": 0, "seq": 0, "ir_down": None, "ir_fl": 0.33, "ir_bl": 0.35,
                      "ir_fr": 0.41, "ir_br": None, "lidar": 3.85},
    "mode_set": {"stamp_ns": 1, "seq": 2, "auto": True, "source": "button"},
    "cmd_obstacle_gait": {"stamp_ns": 7, "seq": 3, "engaged": True, "source": "brain"},
    "mode": {"stamp_ns": 8, "seq": 5, "auto": False, "stopped": False, "reason": "start", "servo_speed": 200,
             "obstacle_gait": False},
    "sensor_ground": {"stamp_ns": 3, "seq": 4, "height_m": 0.047, "ahead_m": 0.252, "unit": "m"},
}


@pytest.mark.parametrize("name", sorted(GOOD))
def test_good_messages_pass(name):
    assert validate(name, GOOD[name]) is GOOD[name]


@pytest.mark.parametrize("name,change,field", [
    ("cmd_walk", {"x": 1.5}, "x"),
    ("cmd_walk", {"source": "hacker"}, "source"),
    ("cmd_walk", {"seq": -1}, "seq"),
    ("cmd_walk", {"stamp_ns": None}, "stamp_ns"),
    ("cmd_walk", {"yaw": 0.1}, "yaw"),
    ("sensor_ranges", {"lidar": "far"}, "lidar"),
    ("mode_set", {"auto": "yes"}, "auto"),
    ("cmd_obstacle_gait", {"engaged": 1}, "engaged"),
    ("cmd_obstacle_gait", {"source": "observer"}, "source"),
    ("cmd_obstacle_gait", {"stamp_ns": -1}, "stamp_ns"),
    ("cmd_obstacle_gait", {"lift_m": 0.06}, "lift_m"),
    ("mode", {"obstacle_gait": "on"}, "obstacle_gait"),
    ("sensor_ground", {"unit": "cm"}, "unit"),
    ("sensor_ground", {"height_m": "0"}, "height_m"),
])
def test_bad_message_is_refused_naming_the_field(name, change, field):
    msg = dict(GOOD[name], **change)
    with pytest.raises(MessageError) as info:
        validate(name, msg)
    assert info.value.field == field
    assert f"'{field}'" in str(info.value)


def test_missing_field_is_named():
    msg = dict(GOOD["cmd_walk"])
    del msg["rotation"]
    with pytest.raises(MessageError, match="'rotation': is required"):
        validate("cmd_walk", msg)


def test_a_mode_without_the_obstacle_gait_still_passes():  # recordings made before it was published
    old = {k: v for k, v in GOOD["mode"].items() if k not in ("obstacle_gait", "servo_speed")}
    assert validate("mode", old) is old


def test_an_obstacle_gait_payload_takes_the_fast_path_and_a_malformed_one_says_why():
    good = b'{"engaged":false,"seq":0,"source":"console","stamp_ns":12}'
    assert payload.decode("cmd_obstacle_gait", good) == {"engaged": False, "seq": 0, "source": "console", "stamp_ns": 12}
    assert payload.decode("cmd_obstacle_gait", good.replace(b",", b", ")) == payload.decode("cmd_obstacle_gait", good)
    for data, code, says in ((b'{"engaged":true,"engaged":false,"seq":0,"source":"console","stamp_ns":1}',
                              "duplicate_field", "field 'engaged' appears twice"),
                             (b'{"engaged":"true","seq":0,"source":"console","stamp_ns":1}', "schema", "'engaged'"),
                             (b'{"engaged":true,"seq":0,"source":"console"}', "schema", "'stamp_ns': is required"),
                             (b'{"engaged":true,"seq":0,"source":"console","stamp_ns":1e400}', "non_finite", "1e400")):
        with pytest.raises(MessageError, match=says) as info:
            payload.decode("cmd_obstacle_gait", data)
        assert info.value.code == code


def test_payload_that_is_not_json_is_refused():
    with pytest.raises(MessageError, match="not_json") as info:
        payload.decode("cmd_walk", b"{x: 1")
    assert info.value.code == "not_json"


def test_canonical_json_is_one_byte_form():
    a = schemas.canonical_json({"b": 1, "a": [1.5, None], "c": "ä"})
    assert a == '{"a":[1.5,null],"b":1,"c":"ä"}'.encode()
    assert schemas.canonical_json(json.loads(a)) == a


def test_robot_constants_are_consistent():
    r = schemas.robot()
    legs = r["legs"]
    assert math.isclose(r["ax12"]["units_per_rad"], 1023 / math.radians(300), rel_tol=1e-6)
    assert 195.3 < r["ax12"]["units_per_rad"] < 195.5
    assert sorted(i for m in legs["mounts"].values() for i in m["servo_ids"]) == list(range(1, 19))
    for name, m in legs["mounts"].items():
        foot = legs["neutral_feet"][name]
        shift = legs["neutral_fore_aft_shift"] * round(math.cos(m["yaw"]) / abs(math.cos(m["yaw"]))) if abs(math.cos(m["yaw"])) > 1e-9 else 0
        assert math.isclose(foot["x"], legs["neutral_radius"] * math.cos(m["yaw"]) + shift, abs_tol=1e-4), name
        assert math.isclose(foot["y"], legs["neutral_radius"] * math.sin(m["yaw"]), abs_tol=1e-4), name
        assert math.hypot(foot["x"], foot["y"]) < legs["max_reach"]
        assert (m["y"] > 0) == (m["side"] == "left")
    ir = r["sensors"]["ir"]
    assert [ir[k]["port"] for k in ("down", "fl", "bl", "fr", "br")] == [0, 1, 2, 3, 4]
    assert math.isclose(ir["fl"]["x"] - ir["bl"]["x"], r["sensors"]["side_ir_fore_aft_m"])
    assert math.isclose(ir["fl"]["y"] - ir["fr"]["y"], r["sensors"]["side_ir_lateral_m"])
    cal = r["ir_calibration"]["GP2Y0A02YK"]
    assert 155 < cal["k"] * cal["min_adc"] ** cal["p"] < 162  # reference 3.1: a=80 is about 159 cm


def test_tripods_cover_every_leg_once():
    legs = schemas.robot()["legs"]
    flat = [leg for t in legs["tripods"] for leg in t]
    assert sorted(flat) == sorted(legs["order"])


def test_non_finite_numbers_are_refused_by_name():
    msg = dict(GOOD["sensor_ranges"], lidar=float("inf"))
    with pytest.raises(MessageError, match="'lidar': is not a finite number"):
        validate("sensor_ranges", msg)


def _number_paths(value, path=()):
    """The path of every number (not a bool) in a message, nested ones included."""
    if isinstance(value, bool):
        return
    if isinstance(value, (int, float)):
        yield path
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from _number_paths(v, path + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _number_paths(v, path + (i,))


def _with(value, path, new):
    if not path:
        return new
    out = copy.deepcopy(value)
    at = out
    for k in path[:-1]:
        at = at[k]
    at[path[-1]] = new
    return out


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_number_anywhere_in_any_message_is_refused_naming_it(bad):
    # the compiled validator's word is final for a schema whose every place is typed (schemas.py
    # _finite_when_valid): this holds that to what the finiteness check would say
    seen = 0
    for name, msg in _agreement_corpus(per_kind=40):  # each refusal is explained by the reference: slow
        try:
            validate(name, msg)
        except MessageError:
            continue
        for path in _number_paths(msg):
            with pytest.raises(MessageError) as err:   # an integer's place says "not of type 'integer'"
                validate(name, _with(msg, path, bad))
            assert err.value.field == ".".join(map(str, path)), (name, path, str(err.value))
            seen += 1
    assert seen > 1000


def test_an_open_schema_place_keeps_the_finiteness_check():
    assert schemas._closed({"type": "object", "properties": {"a": {"type": "number"}}, "additionalProperties": False})
    assert not schemas._closed({"type": "object", "properties": {"a": {}}, "additionalProperties": False})
    assert not schemas._closed({"type": "object", "properties": {"a": {"type": "number"}}})
    assert not schemas._closed({"type": "array"})
    assert not schemas._closed({"type": "object", "properties": {"a": {"$ref": "#/x"}}, "additionalProperties": False})


@functools.lru_cache(maxsize=1)
def _golden_samples() -> dict:
    """The golden recordings' messages by kind (read once for the tests of this file)."""
    from pathlib import Path

    from hexwire.record.recording import load as load_recording

    samples = {}
    for path in sorted((Path(__file__).resolve().parent.parent / "recordings").glob("*.mcap")):
        for r in load_recording(str(path)).records:
            if r.message is not None and r.name:
                samples.setdefault(r.name, []).append(r.message)
    return samples


def _agreement_corpus(per_kind: int = 200):
    """Every message kind of the golden recordings (about per_kind of each, spread over the runs),
    and each mutated field by field."""
    for name, msgs in sorted(_golden_samples().items()):
        yield from ((name, copy.deepcopy(m)) for m in msgs[:: max(1, len(msgs) // per_kind)])
        base = msgs[-1]
        for field in sorted(base):
            without = {k: v for k, v in base.items() if k != field}
            yield name, without
            for odd in ("x", None, True, -1, 1e9, 0.5, [], {}, [1, 1]):
                yield name, dict(base, **{field: odd})
        yield name, dict(base, unexpected=1)
    for name in GOOD:
        yield name, GOOD[name]


def test_fast_validator_agrees_with_the_reference():
    """The compiled validator decides valid messages alone, so it must never accept what
    jsonschema refuses (nor refuse what it accepts), over real messages and field-wise mutations;
    a NaN or infinity it refuses and the reference accepts, and validate() names it."""
    from hexwire.schemas import _all_finite, _fast_validator, _validator

    checked = 0
    for name, msg in _agreement_corpus():
        fast_ok = _fast_validator(name)(msg)
        if _all_finite(msg):
            assert fast_ok == _validator(name).is_valid(msg), (name, msg)
        else:
            assert not fast_ok, (name, msg)
        checked += 1
    assert checked > 1000
