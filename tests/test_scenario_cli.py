"""`hexwire scenario` on the command line: --firmware (refused when bad, passed to the Simulator,
named in the summary and in a --record file's metadata)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hexwire.cli import main
from hexwire.record.recording import load
from hexwire.sim import simulator as simulator_mod
from hexwire.sim.scenario import harness
from hexwire.maze import MAZES_DIR

CORRIDOR = str(MAZES_DIR / "corridor.maze")

pytestmark = pytest.mark.skipif(not (Path(__file__).resolve().parents[1] / "build" / "host" / "libmotor.so").is_file(),
                                reason="firmware host libraries not built (make host-libs)")


def scenario(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "hexwire.cli", "scenario", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_the_json_summary_names_the_host_firmware():
    proc = scenario(CORRIDOR, "--timeout", "3", "--json")
    assert proc.returncode == 1, proc.stderr  # not out of the maze within 3 s
    summary = json.loads(proc.stdout)
    assert summary["firmware"] == "host" and summary["maze"] == "corridor"
    assert summary["sim_time_s"] == pytest.approx(3.0, abs=0.1)


def test_the_text_summary_names_the_firmware_too():
    proc = scenario(CORRIDOR, "--timeout", "3", "--firmware", "host")
    assert proc.returncode == 1 and "corridor seed 0, host firmware: did not leave the maze" in proc.stdout, proc.stderr


def test_a_bad_firmware_is_refused_by_flag():
    proc = scenario(CORRIDOR, "--firmware", "bogus")
    assert proc.returncode == 2
    assert "argument --firmware: invalid choice: 'bogus'" in proc.stderr and proc.stdout == ""


@pytest.fixture
def avr_stand_in(monkeypatch):
    """The real Simulator under a class that records the keywords it is given."""
    real = simulator_mod.Simulator
    calls = []

    class StandIn(real):
        def __init__(self, maze, seed=0, robot="hex1", *, firmware="host", spi_gap_ns=0, elf_dir=None, **kw):
            calls.append(dict(firmware=firmware, spi_gap_ns=spi_gap_ns))
            super().__init__(maze, seed, robot, **kw)

    monkeypatch.setattr(harness, "Simulator", StandIn)  # the name the harness runs
    return calls


def test_avr_reaches_the_simulator_and_the_summary(tmp_path, capsys):
    rec = tmp_path / "avr.mcap"
    assert main(["scenario", CORRIDOR, "--timeout", "2", "--json", "--firmware", "avr", "--record", str(rec)]) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["firmware"] == "avr" and summary["sim_time_s"] == pytest.approx(2.0, abs=0.1)
    assert summary["avr"]["motor"]["f_cpu_hz"] == 16_000_000 and summary["avr"]["sensor"]["f_cpu_hz"] == 8_000_000
    assert summary["avr"]["sensor"]["spi"]["bytes"] > 0  # the edge polled the image under simavr
    assert load(str(rec)).metadata["hexwire"]["firmware"] == "avr"


def test_host_passes_no_firmware_keyword(avr_stand_in, tmp_path, capsys):
    rec = tmp_path / "host.mcap"
    assert main(["scenario", CORRIDOR, "--timeout", "2", "--json", "--record", str(rec)]) == 1
    assert avr_stand_in == [{"firmware": "host", "spi_gap_ns": 0}]  # the simulator's own default
    assert json.loads(capsys.readouterr().out)["firmware"] == "host"
    assert "firmware" not in load(str(rec)).metadata["hexwire"]  # host recordings as they were
