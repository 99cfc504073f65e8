"""The AVR backend refuses an image it cannot run before anything starts, and reports an image
that crashes, jumps to nowhere, hangs or resets with the unit, the PC and the simulated time;
`hexwire sim --firmware avr` then stops instead of serving a dead unit. The failing images are
firmware/hil/fault_image.c built per fault (`make hil-faults`)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hexwire.sim.avr import AvrFault, AvrUnit
from hexwire.sim.firmware import FirmwareError
from hexwire.sim.simulator import Simulator
from sim_helpers import MAZES

ROOT = Path(__file__).resolve().parent.parent
ELF = ROOT / "build" / "firmware"
HIL = ROOT / "build" / "hil"


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["make", "-s", "hil-lib", "hil-faults"], cwd=ROOT, check=True, capture_output=True)


def images_with_sensor(tmp_path: Path, sensor: Path) -> Path:
    shutil.copy(ELF / "motor.elf", tmp_path / "motor.elf")
    shutil.copy(sensor, tmp_path / "sensor.elf")
    return tmp_path


@pytest.mark.parametrize("make, words", [
    (None, "no such image (build it with `make firmware`)"),
    (lambda p: p.write_text("not an image\n"), "not an ELF file"),
    (lambda p: shutil.copy(ROOT / "build" / "host" / "libsensor.so", p), "a 64-bit ELF file, not an AVR image"),
    (lambda p: shutil.copy(HIL / "refused" / "atmega328p.elf", p), "built for AVR architecture avr5, not avr51"),
    (lambda p: shutil.copy(HIL / "refused" / "atmega1281.elf", p),
     "its stack starts at 0x21ff, not at the ATmega1284P's RAMEND 0x40ff"),
    (lambda p: shutil.copy(HIL / "refused" / "no-mmcu.elf", p), "names no MCU and clock in a .mmcu section"),
    (lambda p: shutil.copy(ELF / "motor.elf", p), "no sensor_poll() in its symbols"),
    (lambda p: subprocess.run(["avr-strip", "-o", str(p), str(ELF / "sensor.elf")], check=True),
     "no sensor_poll() in its symbols: not the sensor unit's image, or stripped"),
])
def test_an_image_it_cannot_run_is_refused_by_name(tmp_path, make, words):
    if make is not None:
        make(tmp_path / "sensor.elf")
    with pytest.raises(FirmwareError) as exc:
        AvrUnit("sensor", tmp_path)
    assert str(tmp_path / "sensor.elf") in str(exc.value) and words in str(exc.value)


def test_the_real_images_name_their_part_and_clock():
    assert AvrUnit("sensor").f_cpu == 8_000_000
    assert AvrUnit("motor").f_cpu == 16_000_000


@pytest.mark.parametrize("fault, words, where", [
    ("opcode", r'simavr reports "CORE: \*\*\* [0-9a-f]+: Invalid Opcode', r"\(sensor_poll\)"),
    ("nowhere", "jumped past the end of its code", r"\(outside any function\)"),
    ("hang", "hung: its main loop has not come round for 250 ms", r"\(sensor_poll\)"),
    ("watchdog", r"reset itself \(the watchdog, or a jump to the reset vector\)", r"0x0000"),
])
def test_a_failing_image_is_reported_with_unit_pc_and_time(tmp_path, fault, words, where):
    sim = Simulator(MAZES / "corridor.maze", firmware="avr",
                    elf_dir=images_with_sensor(tmp_path, HIL / "faults" / fault / "sensor.elf"))
    with pytest.raises(AvrFault) as exc:
        sim.advance(1.0)
    msg = str(exc.value)
    assert msg.startswith("sensor unit: ") and re.search(words, msg), msg
    assert re.search(r"at PC 0x[0-9a-f]{4} ", msg) and re.search(where, msg), msg
    seconds = float(re.search(r"at ([0-9.]+) s of simulated time", msg).group(1))
    assert 0.0 < seconds < 0.5
    with pytest.raises(AvrFault):  # and it stays dead
        sim.advance(0.1)


def test_a_healthy_test_image_answers_on_the_wire(tmp_path):
    """the 'none' image answers each byte with its complement: the one-byte lag, on simavr; the
    first byte after reset is SPDR's reset value"""
    sim = Simulator(MAZES / "corridor.maze", firmware="avr",
                    elf_dir=images_with_sensor(tmp_path, HIL / "faults" / "none" / "sensor.elf"))
    sim.advance(0.5)
    assert sim.spi_transfer("sensor", 25_000, bytes([0x01, 0x02, 0x03])) == bytes([0x00, 0xFE, 0xFD])
    sim.advance(0.01)
    assert sim.spi_transfer("sensor", 25_000, bytes([0x10, 0x20])) == bytes([0xFC, 0xEF])
    stats = sim.firmware_stats()["sensor"]
    assert stats["spi"]["late"] == 0 and stats["spi"]["bytes"] == 5 and stats["spi"]["collisions"] == 0


def test_a_late_load_goes_out_wrong_and_is_counted(tmp_path):
    """the 'slow' image loads SPDR 30 us after each byte: at 25 kHz back to back (20 us to the next
    sampling edge) the write collides and the master reads the echo of its own byte, as on the
    wire; with a 20 us gap between bytes the same image is in time"""
    sim = Simulator(MAZES / "corridor.maze", firmware="avr",
                    elf_dir=images_with_sensor(tmp_path, HIL / "faults" / "slow" / "sensor.elf"))
    sim.advance(0.5)
    assert sim.spi_transfer("sensor", 25_000, bytes([0x01, 0x02, 0x03])) == bytes([0x00, 0x01, 0x02])
    spi = sim.firmware_stats()["sensor"]["spi"]
    assert spi["late"] == 2 and spi["margin_min_cycles"] < 0
    assert 240 <= spi["arrival_to_spdr_worst_cycles"] <= 300  # 30 us at 8 MHz, and the ISR's entry

    gapped = Simulator(MAZES / "corridor.maze", firmware="avr", spi_gap_ns=20_000,
                       elf_dir=images_with_sensor(tmp_path, HIL / "faults" / "slow" / "sensor.elf"))
    gapped.advance(0.5)
    t0 = gapped.t_ns
    assert gapped.spi_transfer("sensor", 25_000, bytes([0x01, 0x02, 0x03])) == bytes([0x00, 0xFE, 0xFD])
    assert gapped.t_ns - t0 == 3 * 320_000 + 2 * 20_000
    spi = gapped.firmware_stats()["sensor"]["spi"]
    assert spi["late"] == 0 and spi["margin_min_cycles"] > 0


def test_hexwire_sim_stops_instead_of_serving_a_dead_unit(tmp_path):
    (tmp_path / "elf").mkdir()
    d = images_with_sensor(tmp_path / "elf", HIL / "faults" / "opcode" / "sensor.elf")
    env = dict(os.environ, HEXWIRE_ELF_DIR=str(d))
    proc = subprocess.run([sys.executable, "-m", "hexwire.cli", "sim", "--maze", str(MAZES / "corridor.maze"),
                           "--firmware", "avr", "--spi-dir", str(tmp_path / "spi"), "--rate", "20",
                           "--duration", "5"],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 3, proc.stderr
    assert "hexwire sim: sensor unit: simavr reports" in proc.stderr and "Invalid Opcode" in proc.stderr
    assert "stopped (a unit's firmware failed)" in proc.stderr
    assert not (tmp_path / "spi" / "spi1.0.sock").exists()
