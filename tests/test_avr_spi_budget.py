"""The real AVR images under simavr (firmware/hil/spi_isr_cycles): the SPI interrupt's time from
its entry to the SPDR load against the budget (half an SCK period at 25 kHz: 320 cycles at 16 MHz,
160 at 8 MHz), and the MISO bytes each image produces for the vector file's transactions against
what the host build of the same sources (the simulator's libsensor.so / libmotor.so) produces."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from hexwire.sim.firmware import MotorUnit, SensorUnit
from hexwire.sim.simulator import Simulator
from sim_helpers import MAZES

ROOT = Path(__file__).resolve().parent.parent
HARNESS = ROOT / "build" / "hil" / "spi_isr_cycles"
VECTORS = ROOT / "schemas" / "vectors" / "frames.txt"
F_CPU = {"sensor": 8_000_000, "motor": 16_000_000}
BUDGET = {"sensor": 160, "motor": 320}
BYTE_US = 320  # 8 bits at 25 kHz
QUIET_US = 1000  # the harness's quiet time before each transaction
MAX_LENGTH = 20


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(
        ["make", "-s", "build/hil/spi_isr_cycles", "build/firmware/sensor.elf", "build/firmware/motor.elf",
         "host-libs"],
        cwd=ROOT, check=True, capture_output=True)


def run_harness(unit: str, rounds: int, **env: str) -> tuple[dict[str, list[str]], list[tuple[str, list[int]]]]:
    out = subprocess.run(
        [str(HARNESS), str(ROOT / "build" / "firmware" / f"{unit}.elf"), str(F_CPU[unit]), str(VECTORS), str(rounds)],
        check=True, capture_output=True, text=True, timeout=120,
        env={**{k: v for k, v in os.environ.items() if not k.startswith("HIL_")}, **env}).stdout
    keys: dict[str, list[str]] = {}
    miso: list[tuple[str, list[int]]] = []
    for line in out.splitlines():
        w = line.split()
        if not w:
            continue
        if w[0] == "miso":
            miso.append((w[1], [int(b, 16) for b in w[2:]]))
        else:
            keys[w[0]] = w[1:]
    return keys, miso


def transactions() -> list[tuple[str, list[int], int]]:
    """the harness's transactions in its order: valid MOSI frames, 2016 form first, then v2 form;
    each followed by the ACK slot and, for a data request, the reply's clocking bytes; with the
    index of the ACK slot"""
    forms: list[list[tuple[str, list[int], int]]] = [[], []]
    for line in VECTORS.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        col = [c.strip() for c in line.split("|")]
        if "mosi" not in col[1] or not col[3].startswith("frame "):
            continue
        b = [int(x, 16) for x in col[2].split()]
        v2 = next((x for x in b if x != 0), 0) == 0xE5
        slot = len(b)
        b.append(0)
        if "data_request" in col[3]:
            b += [0] * (MAX_LENGTH + 5)
        forms[v2].append((col[0], b, slot))
    return forms[0] + forms[1]


def host_miso(unit: str) -> list[tuple[str, list[int]]]:
    fw = SensorUnit() if unit == "sensor" else MotorUnit()
    t_us = 10_000
    fw.init(0)
    out = []
    for name, mosi, _ in transactions():
        t_us += QUIET_US
        fw.set_time_ns(t_us * 1000)
        fw.poll()
        got = []
        for b in mosi:
            t_us += BYTE_US
            fw.set_time_ns(t_us * 1000)
            got.append(fw.spi_byte(b))
        out.append((name, got))
    return out


@pytest.mark.parametrize("unit", ["sensor", "motor"])
def test_avr_image_answers_as_the_host_build(unit):
    keys, avr = run_harness(unit, rounds=1)
    assert keys["missed"][0] == "0"
    host = host_miso(unit)
    assert [n for n, _ in avr] == [n for n, _ in host]
    for (name, a), (_, h) in zip(avr, host):
        assert a == h, f"{unit} {name}: AVR image {bytes(a).hex(' ')} host build {bytes(h).hex(' ')}"
    # every frame answered in its ACK slot (the byte clocked after it: the one-byte lag)
    answers = {0x0F, 0x1F, 0xEA, 0xDA, 0x35}  # ACK, FAIL, v2_ack, v2_ack_switched, v2_fail
    for (name, a), (_, _, slot) in zip(avr, transactions()):
        assert a[slot] in answers, f"{unit} {name}: ACK slot {a[slot]:02X}"
    # both units took some of the frames and refused others (the sensor takes data requests only)
    slots = [a[slot] for (_, a), (_, _, slot) in zip(avr, transactions())]
    assert 0x0F in slots and 0x1F in slots and 0xDA in slots


def test_harness_refuses_what_is_not_an_atmega1284p_image(tmp_path):
    bad = subprocess.run([str(HARNESS), str(tmp_path / "missing.elf"), "16000000", str(VECTORS)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "no such image" in bad.stderr
    host = subprocess.run([str(HARNESS), str(ROOT / "build" / "host" / "libmotor.so"), "16000000", str(VECTORS)],
                          capture_output=True, text=True)
    assert host.returncode == 2 and "a 64-bit ELF file, not an AVR image" in host.stderr


# measured with the engine answering first (issue 12: the plan for the next byte, the load, then
# the decoder, the verdict and the handlers): worst entry->SPDR sensor 99 cycles (a type byte),
# motor 207 (the last byte of a 2016 walk, whose fields the unit checks before the ACK); the
# harness is deterministic, a regression past these fails
CEILING = {"sensor": 110, "motor": 230}
# 12 rounds: long enough for the motor unit's boot, servo scan and stand-up traffic on the UART
ROUNDS = 12


@pytest.fixture(scope="module")
def figures():
    return {unit: run_harness(unit, rounds=ROUNDS)[0] for unit in F_CPU}


@pytest.mark.parametrize("unit", ["sensor", "motor"])
def test_spi_interrupt_no_slower_than_measured(unit, figures):
    keys = figures[unit]
    assert keys["missed"][0] == "0"
    assert int(keys["entry_to_spdr"][1]) <= CEILING[unit], keys["worst_byte"]


@pytest.mark.parametrize("unit", ["sensor", "motor"])
def test_spi_interrupt_median_within_budget(unit, figures):
    assert int(figures[unit]["entry_to_spdr"][3]) <= BUDGET[unit]


# from the byte's arrival (SPIF set) to the load, with the wait for a critical section or another
# interrupt, on every byte of every vector transaction in both forms: within the budget
# (measured at 12 rounds: sensor 113 of 160, motor 207 of 320)
@pytest.mark.parametrize("unit", ["sensor", "motor"])
def test_spi_interrupt_loads_spdr_within_budget(unit, figures):
    keys = figures[unit]
    assert int(keys["arrival_to_spdr"][1]) <= BUDGET[unit], keys["worst_byte"]
    assert int(keys["margin_min"][0]) >= 0
    assert keys["late"][0] == "0"


# the same with the units at their normal work: the sensor unit with the LIDAR's PWM line driven
# (its pin-change interrupt stamping both edges, 33 cm and 123 cm), the motor unit 4 s after
# boot (stood up, walking on the vectors' walk frames, servo traffic on the UART)
@pytest.mark.parametrize("unit,env", [
    ("sensor", {"HIL_LIDAR_US": "330"}),
    ("sensor", {"HIL_LIDAR_US": "1230"}),
    ("motor", {"HIL_WARMUP_MS": "4000"}),
])
def test_spi_budget_holds_at_work(unit, env):
    keys, miso = run_harness(unit, ROUNDS, **env)
    assert keys["missed"][0] == "0"
    assert keys["late"][0] == "0"
    assert int(keys["arrival_to_spdr"][1]) <= BUDGET[unit], keys["worst_byte"]
    if "HIL_LIDAR_US" in env:  # the replies carry the distance the line was driven with, give or
        # take the stamps' jitter (an edge stamped late by an interrupt: 1 cm is 10 us, 80 cycles)
        cm = int(env["HIL_LIDAR_US"]) // 10
        reply = dict(miso)["v2_request_sensor_data"]  # the v2 round comes after the first pulses
        assert reply[7] == 0xE5 and reply[8] >> 2 == 0x24 and reply[9] == 7, bytes(reply).hex(" ")
        assert abs((reply[15] << 8 | reply[16]) - cm) <= 1, bytes(reply).hex(" ")


# the main loop's longest stretch with interrupts off (measured: sensor 13 cycles in hal_micros,
# motor 19 in spi_link_debug_sent, 24 for the stale-bus reset; before, motor 449 while
# spi_link_publish copied the replies)
IRQ_OFF_CEILING = {"sensor": 24, "motor": 40}


@pytest.mark.parametrize("unit", ["sensor", "motor"])
def test_main_loop_critical_sections_are_short(unit, figures):
    keys = figures[unit]
    assert int(keys["irq_off_worst"][0]) <= IRQ_OFF_CEILING[unit], " ".join(keys["irq_off_worst"])


@pytest.mark.parametrize("unit", ["sensor", "motor"])
def test_the_simulators_wire_answers_as_the_host_build(unit):
    """The same transactions through the simulator in both builds, at 25 kHz back to back: the AVR
    images under simavr with the SPI master at the wire's clock (MISO sampled at each byte's first
    edge, a late load goes out wrong) give byte for byte what the host builds give, once both have
    booted (the AVR image takes real time to, so the first LIDAR pulses come before it listens) and
    the robot has stood up (the down IR reads the body's height changing until then)."""
    sims = {fw: Simulator(MAZES / "corridor.maze", firmware=fw) for fw in ("host", "avr")}
    got: dict[str, list[bytes]] = {fw: [] for fw in sims}
    for fw, sim in sims.items():
        # the two units sample the ADC at their own times: with the IRs' noise, on the down IR's
        # shallow stretch of its curve, each would filter other samples; this compares the wires
        for ir in sim.ir:
            ir.curve.noise = 0.0
        sim.advance(3.0)  # past the stand-up: the body, and so the down IR, still
        for _, mosi, _ in transactions():
            sim.advance(QUIET_US * 1e-6)
            got[fw].append(sim.spi_transfer(unit, 25_000, bytes(mosi)))
    for (name, _, _), h, a in zip(transactions(), got["host"], got["avr"]):
        assert a == h, f"{unit} {name}: AVR image {a.hex(' ')} host build {h.hex(' ')}"
    spi = sims["avr"].firmware_stats()[unit]["spi"]
    assert spi["late"] == 0 and spi["collisions"] == 0 and spi["bytes"] == sum(len(m) for _, m, _ in transactions())
