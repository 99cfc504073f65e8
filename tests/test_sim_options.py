"""The simulator options of the command lines (hexwire.sim.options): --firmware and --spi-gap-us
turned into Simulator(...) keywords, only what differs from the defaults, and `hexwire sim`
constructing its Simulator with them."""

import math

import pytest

from hexwire.cli import build_parser, main
from hexwire.sim import options
from hexwire.sim.options import OptionError, sim_options, spi_gap_us_to_ns
from hexwire.sim.simulator import SimError
from sim_helpers import MAZES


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
