"""The simulator options of the command lines (hexwire.sim.options): --firmware, --spi-gap-us,
--slip and --start-pose turned into Simulator(...) keywords, only what differs from the defaults,
and `hexwire sim` constructing its Simulator with them; bad values refused by flag with the reason."""

import math

import pytest

from hexwire.cli import build_parser, main
from hexwire.sim import options
from hexwire.maze import load
from hexwire.sim.options import (OptionError, check_slip, check_start_pose, parse_start_pose, robot_radius_m,
                                 sim_options, spi_gap_us_to_ns)
from hexwire.sim.simulator import SimError, Simulator
from sim_helpers import MAZES, need_host_libs


class WithBackend:
    def __init__(self, maze, seed=0, robot="hex1", *, slip=0.0, faults=None, lib_dir=None, firmware="host",
                 spi_gap_ns=0, elf_dir=None):
        pass


def test_host_and_no_gap_pass_nothing():
    assert sim_options() == {}
    assert sim_options("host", 0) == {}


def test_avr_and_a_gap_pass_their_keywords():
    assert sim_options("avr") == {"firmware": "avr"}
    assert sim_options("host", 1500) == {"spi_gap_ns": 1500}
    assert sim_options("avr", 40) == {"firmware": "avr", "spi_gap_ns": 40}


def test_bad_values_are_refused():
    with pytest.raises(OptionError, match="--firmware 'bogus': must be one of host, avr"):
        sim_options("bogus")
    for bad in (-1, -0.001, math.nan, math.inf):
        with pytest.raises(OptionError, match=f"--spi-gap-us {bad}: the SPI master's inter-byte gap must be a "
                                              "non-negative number of microseconds"):
            spi_gap_us_to_ns(bad)
    assert spi_gap_us_to_ns(0) == 0 and spi_gap_us_to_ns(1.5) == 1500 and spi_gap_us_to_ns(0.0004) == 0


def test_missing_elfs_names_each(tmp_path):
    assert options.missing_elfs(tmp_path) == [tmp_path / "sensor.elf", tmp_path / "motor.elf"]
    (tmp_path / "sensor.elf").write_bytes(b"")
    assert options.missing_elfs(tmp_path) == [tmp_path / "motor.elf"]
    assert options.avr_elf_dir().parts[-2:] == ("build", "firmware")


@pytest.fixture
def constructed(monkeypatch):
    """hexwire sim's Simulator replaced by one that records its keywords and stops the run."""
    calls = []

    class Recording(WithBackend):
        def __init__(self, *args, **kw):
            calls.append(kw)
            raise SimError("stop here")

    monkeypatch.setattr("hexwire.sim.cli.Simulator", Recording)
    return calls


@pytest.mark.parametrize("flags, keywords", [
    ([], {}),
    (["--firmware", "host"], {}),
    (["--firmware", "avr"], {"firmware": "avr"}),
    (["--spi-gap-us", "2.5"], {"spi_gap_ns": 2500}),
    (["--firmware", "avr", "--spi-gap-us", "0"], {"firmware": "avr"}),
    (["--slip", "0"], {}),
    (["--slip", "0.05"], {"slip": 0.05}),
    (["--start-pose", "0.5,0.45,0.3"], {"start_pose": (0.5, 0.45, 0.3)}),
    (["--start-pose", "0.5,0.4,7"], {"start_pose": (0.5, 0.4, pytest.approx(7 - 2 * math.pi))}),
])
def test_hexwire_sim_passes_the_options_to_the_simulator(constructed, flags, keywords, tmp_path, capsys):
    assert main(["sim", "--maze", str(MAZES / "corridor.maze"), "--spi-dir", str(tmp_path), "--seed", "4"] + flags) == 2
    assert "hexwire sim: stop here" in capsys.readouterr().err
    assert constructed == [dict(seed=4, robot="hex1", **keywords)]


def test_every_command_offers_the_same_firmwares():
    assert options.DEFAULT_FIRMWARE == options.FIRMWARES[0]

    for command in ("sim", "scenario", "run"):
        sub = next(a for a in build_parser([command])._actions if a.dest == "command")
        flag = next(a for a in sub.choices[command]._actions if "--firmware" in a.option_strings)
        assert tuple(flag.choices) == options.FIRMWARES and flag.default == "host", command


def test_brain_does_not_load_the_simulator():
    import subprocess
    import sys

    code = ("import sys; from hexwire.cli import build_parser; build_parser(['brain']); "
            "print([m for m in ('numpy', 'hexwire.sim') if m in sys.modules])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stderr


def test_slip_and_start_pose_pass_only_when_given():
    assert sim_options(slip=0.0, start_pose=None) == {}
    assert sim_options(slip=0.1, start_pose=(1.0, 0.4, 0.0)) == {"slip": 0.1, "start_pose": (1.0, 0.4, 0.0)}


@pytest.mark.parametrize("slip, reason", [
    (math.nan, "--slip nan: not a number (NaN)"),
    (-0.01, "--slip -0.01: negative"),
    (0.5, "--slip 0.5: 0.5 or more would scale a motion by as little as 0.5"),
    (0.9, "--slip 0.9: 0.5 or more"),
    (math.inf, "--slip inf: 0.5 or more"),
])
def test_a_bad_slip_is_refused_with_the_reason(slip, reason):
    with pytest.raises(OptionError) as exc:
        check_slip(slip)
    assert str(exc.value).startswith(reason) and "[0, 0.5)" in str(exc.value)
    assert check_slip(0) == 0.0 and check_slip(0.49) == 0.49


CORRIDOR_WALL = "the wall (0, 0.8)-(3.2, 0.8)"  # the corridor's north wall, one line along the maze


@pytest.mark.parametrize("text, reason", [
    ("1,2", "expected X,Y,HEADING"),
    ("1,2,3,4", "expected X,Y,HEADING"),
    ("1,y,0", "Y 'y' is not a number"),
    ("1,nan,0", "Y 'nan' is not a finite number"),
    ("1,0.4,inf", "HEADING 'inf' is not a finite number"),
])
def test_a_malformed_start_pose_is_refused(text, reason):
    with pytest.raises(OptionError, match=reason):
        parse_start_pose(text)


@pytest.mark.parametrize("pose, reason", [
    ((3.5, 0.4, 0.0), "(3.5, 0.4) is outside the maze (x in 0..3.2 m, y in 0..0.8 m)"),
    ((1.0, -0.1, 0.0), "(1, -0.1) is outside the maze"),
    ((1.0, 0.8, 0.0), "(1, 0.8) is outside the maze"),
    ((0.0, 0.4, 0.0), "(0, 0.4) is outside the maze"),
    ((1.0, 0.7, 0.0), f"(1, 0.7) is 0.100 m from {CORRIDOR_WALL}, closer than the robot's radius (0.134 m"),
    ((0.05, 0.4, 0.0), "(0.05, 0.4) is 0.050 m from the wall (0, 0.8)-(0, 0)"),
])
def test_a_start_pose_the_robot_cannot_stand_on_is_refused_saying_which(pose, reason):
    maze = load(MAZES / "corridor.maze")
    with pytest.raises(OptionError) as exc:
        check_start_pose(maze, pose)
    assert reason in str(exc.value)


def test_a_start_pose_on_a_wall_is_inside_it():
    maze = load(MAZES / "l-turn.maze")  # x = 2.4 from y 0.8 to 1.6: the wall east of tile (0, 2)
    with pytest.raises(OptionError, match=r"\(2.4, 1.2\) is inside the wall \(2.4, 1.6\)-\(2.4, 0.8\)"):
        check_start_pose(maze, (2.4, 1.2, 0.0))


def test_a_start_pose_is_taken_with_its_heading_wrapped_where_its_body_and_feet_fit():
    maze = load(MAZES / "corridor.maze")
    r = robot_radius_m()
    assert r == pytest.approx(math.hypot(0.12, 0.06))
    with pytest.raises(OptionError, match="foot"):   # the body fits a radius from the wall, the feet do not
        check_start_pose(maze, (1.0, 0.8 - r - 1e-9, 0.0))
    # 0.15 m from the wall, the folded middle foot (0.18 m to the side) would be through it at power-on
    with pytest.raises(OptionError, match=r"the lm foot at power-on \(0.180 m from the body centre\) would be beyond "
                                          r"the wall \(0, 0.8\)-\(3.2, 0.8\)"):
        check_start_pose(maze, (1.0, 0.65, 0.0))
    assert check_start_pose(maze, (1.0, 0.58, 0.0)) == (1.0, 0.58, 0.0)   # the feet 0.2 m to the side at most
    assert check_start_pose(maze, (1.0, 0.4, -4.0)) == (1.0, 0.4, pytest.approx(2 * math.pi - 4.0))
    assert check_start_pose(maze, (3.15, 0.4, 0.0))[0] == 3.15  # in the exit gap's mouth: no wall near


@pytest.mark.parametrize("command", ["sim", "scenario"])
@pytest.mark.parametrize("flags, reason", [
    (["--slip", "nan"], "--slip nan: not a number (NaN)"),
    (["--slip", "-0.2"], "--slip -0.2: negative"),
    (["--slip", "0.5"], "--slip 0.5: 0.5 or more"),
    (["--start-pose", "0.5,0.4"], "--start-pose '0.5,0.4': expected X,Y,HEADING"),
    (["--start-pose", "5,0.4,0"], "(5, 0.4) is outside the maze"),
    (["--start-pose", "1.6,0.8,0"], "(1.6, 0.8) is outside the maze"),
    (["--start-pose", "1.6,0.75,0"], "(1.6, 0.75) is 0.050 m from the wall"),
])
def test_the_commands_refuse_a_bad_slip_or_start_pose_by_flag(command, flags, reason, tmp_path, capsys):
    maze = str(MAZES / "corridor.maze")
    argv = ["sim", "--maze", maze, "--spi-dir", str(tmp_path)] if command == "sim" else \
        ["scenario", maze, "--record", str(tmp_path / "r.mcap")]
    assert main(argv + flags) == 2
    out = capsys.readouterr()
    assert f"hexwire {command}: " in out.err and reason in out.err and out.out == ""
    assert list(tmp_path.iterdir()) == []  # refused before anything is made


def test_the_simulator_starts_at_the_pose_and_says_so():
    need_host_libs()
    sim = Simulator(MAZES / "l-turn.maze", seed=2, slip=0.05, start_pose=(0.45, 0.35, 0.3))
    t = sim.truth()
    assert (t["x"], t["y"], t["heading"]) == pytest.approx((0.45, 0.35, 0.3), abs=0.002)
    s = sim.summary()
    assert s["slip"] == 0.05 and s["start_pose"] == [0.45, 0.35, 0.3]
    default = Simulator(MAZES / "l-turn.maze").summary()
    assert default["slip"] == 0.0 and default["start_pose"] == [0.4, 0.4, 0.0]
    with pytest.raises(SimError, match="inside the wall"):
        Simulator(MAZES / "l-turn.maze", start_pose=(0.8, 0.8, 0.0))
    with pytest.raises(SimError, match="--slip 0.5: 0.5 or more"):
        Simulator(MAZES / "l-turn.maze", slip=0.5)
