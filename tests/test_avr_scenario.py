"""The AVR images as the robot: `hexwire scenario --firmware avr` runs both ELFs under simavr with
the edge and the brain in the loop, and the robot leaves the corridor with a bar (crossed in the
obstacle gait, no foot meeting it) and the L-turn with no collision and no two legs closer than
motor.gait.leg_clearance, with no
late SPDR load on either unit at 25 kHz, no AX-12 byte lost to the direction pin, and the stack
well inside the RAM."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hexwire import schemas
from sim_helpers import MAZES

RAM_BYTES = 16 * 1024


def scenario(maze: str) -> dict:
    proc = subprocess.run([sys.executable, "-m", "hexwire.cli", "scenario", str(MAZES / maze), "--firmware", "avr",
                           "--json", "--timeout", "120"], capture_output=True, text=True, timeout=600)
    assert proc.returncode in (0, 1), proc.stderr
    return json.loads(proc.stdout)


@pytest.fixture(scope="module", params=["corridor-bar.maze", "l-turn.maze"])
def walk(request) -> dict:
    return scenario(request.param)


def test_the_avr_robot_leaves_the_maze_without_a_collision(walk):
    assert walk["firmware"] == "avr"
    assert walk["exited"] is True and walk["collisions"] == 0 and walk["obstacle_contacts"] == 0, walk
    assert walk["min_leg_clearance_m"] >= schemas.robot()["motor"]["gait"]["leg_clearance"], walk
    if walk["maze"] == "corridor-bar":
        assert walk["obstacle_gait_s"] > 0, walk


@pytest.mark.parametrize("unit, f_cpu", [("motor", 16_000_000), ("sensor", 8_000_000)])
def test_no_late_spdr_load_at_25_khz(walk, unit, f_cpu):
    st = walk["avr"][unit]
    assert st["f_cpu_hz"] == f_cpu
    spi = st["spi"]
    assert spi["bytes"] > 1000  # the edge polled it all the way
    assert spi["late"] == 0 and spi["collisions"] == 0, spi
    budget = f_cpu // (2 * 25_000)
    assert spi["arrival_to_spdr_worst_cycles"] <= budget and spi["margin_min_cycles"] >= 0, spi


def test_no_servo_byte_lost_to_the_direction_pin(walk):
    uart = walk["avr"]["motor"]["uart"]
    assert uart["sent"] > 10_000 and uart["received"] > 10_000
    assert uart["tx_lost"] == 0 and uart["rx_lost"] == 0 and uart["rx_overrun"] == 0, uart


@pytest.mark.parametrize("unit", ["motor", "sensor"])
def test_the_stack_stays_well_inside_the_ram(walk, unit):
    stack = walk["avr"][unit]["stack"]
    assert 0 < stack["high_water_bytes"] < 2048 and stack["min_free_bytes"] > RAM_BYTES // 2, stack


def test_no_interrupt_runs_long(walk):
    """every vector's worst entry-to-RETI well under a byte of the SPI bus (5120 cycles at 16 MHz)"""
    for unit, st in walk["avr"].items():
        assert "SPI_STC" in st["vectors"], unit
        for name, v in st["vectors"].items():
            assert v["worst_cycles"] < 2000, (unit, name, v)
