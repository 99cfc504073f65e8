"""`hexwire frame` as a person runs it: the installed command line tool in a subprocess."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hexwire.frame.table import MESSAGES

from vectors import load

TOOL = shutil.which("hexwire", path=str(Path(sys.executable).parent)) or "hexwire"


def run(*args):
    return subprocess.run([TOOL, "frame", *args], capture_output=True, text=True)


def test_decode_walk_example():
    r = run("decode", "00", "87", "04", "FF", "7F", "81", "01")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["message"] == "walk"
    assert out["parity"] == {"header": "ok", "payload": "ok"}
    assert {k: v["value"] for k, v in out["fields"].items()} == {"x": 1.0, "y": 0.0, "rotation": 0.01, "auto": True}


def test_encode_walk_example():
    r = run("encode", "walk", "x=1", "y=0", "rotation=0", "auto=1")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "00 84 04 FF 7F 7F 01"


@pytest.mark.parametrize("vec", load(), ids=str)
def test_decode_every_vector(vec):
    r = run("decode", vec.data.hex(" "), *(["--v2-only"] if vec.v2_only else []))
    if vec.kind == "error":
        assert r.returncode == 1
        assert json.loads(r.stdout)["error"] == vec.what
        assert "bad frame" in r.stderr
    elif vec.kind == "raw":
        assert r.returncode == 0 and json.loads(r.stdout)["raw_byte"] == vec.what
    else:
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["message"] == vec.what


EXAMPLES = {
    "data_request": ["requested_id=sensor_data"], "busy_rotating": ["busy=1"], "return_to_neutral": [],
    "set_obstacle_gait": ["enabled=true"], "set_servo_speed": ["speed=200"],
    "walk": ["x=0.5", "y=-0.25", "rotation=0", "auto=0"],
    "servo_status": ["answering=0x3FFFF", "duplicated=0", "error_flags_any=0", "last_error_id=0",
                     "last_error_flags=0", "max_temperature=40", "min_voltage=11.9", "rx_timeouts=0",
                     "rx_bad_packets=0", "step_count=3"],
    "debug_string": ["seq=1", "text=hello robot"],
    "sensor_data": ["ir_down=null", "ir_fl=0.33", "ir_bl=0.35", "ir_fr=0.41", "ir_br=0.4", "lidar=3.85"],
    "corridor_data": ["lidar=1.08", "down=0.12", "left=0.34", "right=null"],
}


def test_examples_cover_the_table():
    assert set(EXAMPLES) == {m.name for m in MESSAGES}


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_encode_every_message_and_decode_it_back(name):
    r = run("encode", name, *EXAMPLES[name])
    assert r.returncode == 0, r.stderr
    back = run("decode", r.stdout.strip())
    assert back.returncode == 0, back.stderr
    assert json.loads(back.stdout)["message"] == name


@pytest.mark.parametrize("args,needle", [
    (["encode", "walk", "x=2", "y=0", "rotation=0", "auto=1"], "field 'x'"),
    (["encode", "walk", "x=1", "y=0", "auto=1"], "field 'rotation': is required"),
    (["encode", "walk", "x=1", "y=0", "rotation=0", "auto=1", "speed=3"], "field 'speed'"),
    (["encode", "set_servo_speed", "speed=4000"], "field 'speed'"),
    (["encode", "sensor_data", "ir_down=2.55", "ir_fl=0", "ir_bl=0", "ir_fr=0", "ir_br=0", "lidar=0"], "invalid"),
])
def test_bad_encode_names_the_field(args, needle):
    r = run(*args)
    assert r.returncode == 1
    assert needle in r.stderr


def test_encode_v2_and_decode_detects_the_form():
    r = run("encode", "--v2", "walk", "x=1", "y=0", "rotation=0", "auto=0")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "00 E5 87 04 FF 7F 7F 00 28 44"
    out = json.loads(run("decode", r.stdout.strip()).stdout)
    assert out["protocol"] == "v2" and out["crc"] == "0x2844" and out["message"] == "walk"
    assert json.loads(run("decode", "00 87 04 FF 7F 81 01").stdout)["protocol"] == "2016"


def test_bad_crc_names_both_values():
    r = run("decode", "00 E5 87 04 7F 7F FF 00 28 44")  # the incident's two flips, in v2 form
    assert r.returncode == 1
    out = json.loads(r.stdout)
    assert out["error"] == "crc" and "0x2844" in out["detail"] and "carries" in out["detail"]


def test_v2_only_refuses_a_2016_frame():
    r = run("decode", "--v2-only", "00 87 04 FF 7F 81 01")
    assert r.returncode == 1 and json.loads(r.stdout)["error"] == "form" and "0xe5" in r.stderr


def test_bad_parity_names_the_bit():
    r = run("decode", "00 87 04 FF 7F 81 00")
    assert r.returncode == 1
    out = json.loads(r.stdout)
    assert out["error"] == "payload_parity" and "bit 1" in out["detail"]
    assert out["parity"]["payload"] == "bad (bit 1)"


def test_bad_length_names_the_length():
    r = run("decode", "00 87 15" + " 00" * 21)
    assert r.returncode == 1 and "length byte 21" in r.stdout and "limit of 20" in r.stdout


def test_not_hex_is_a_usage_error():
    r = run("decode", "00 8G")
    assert r.returncode == 2 and "'8G' is not hex" in r.stderr
