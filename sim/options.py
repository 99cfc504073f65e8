"""The simulator options the command lines share (`hexwire sim`, `hexwire scenario`, `hexwire run`):
which firmware runs in the loop and the modelled SPI master's inter-byte gap, and the keyword
arguments of `Simulator(...)` they turn into.

Only what differs from the simulator's defaults is passed, so a host run constructs the Simulator
exactly as before the AVR backend existed."""

from __future__ import annotations

import math
from pathlib import Path

from .avr import elf_dir as avr_elf_dir

FIRMWARES = ("host", "avr")   # host: the firmware's host build (build/host/*.so); avr: the ELFs under simavr
DEFAULT_FIRMWARE = "host"
ELF_UNITS = ("sensor", "motor")


class OptionError(ValueError):
    """A simulator option that cannot work, with the reason."""


def missing_elfs(elf_dir: Path | None = None) -> list[Path]:
    """The AVR images `--firmware avr` needs that are not there."""
    d = elf_dir or avr_elf_dir()
    return [d / f"{u}.elf" for u in ELF_UNITS if not (d / f"{u}.elf").is_file()]


def spi_gap_us_to_ns(us: float) -> int:
    """--spi-gap-us in whole nanoseconds; refuses a negative, infinite or NaN gap."""
    if not (isinstance(us, (int, float)) and math.isfinite(us) and us >= 0):
        raise OptionError(f"--spi-gap-us {us}: the SPI master's inter-byte gap must be a non-negative number of "
                          "microseconds")
    return round(us * 1000)


def sim_options(firmware: str = DEFAULT_FIRMWARE, spi_gap_ns: int = 0) -> dict:
    """The keyword arguments of Simulator(...) for these options: `firmware` only when it is not
    "host", `spi_gap_ns` only when it is not 0."""
    if firmware not in FIRMWARES:
        raise OptionError(f"--firmware {firmware!r}: must be one of {', '.join(FIRMWARES)}")
    if not isinstance(spi_gap_ns, int) or spi_gap_ns < 0:
        raise OptionError(f"spi_gap_ns {spi_gap_ns!r}: must be a non-negative integer")
    options: dict = {}
    if firmware != DEFAULT_FIRMWARE:
        options["firmware"] = firmware
    if spi_gap_ns:
        options["spi_gap_ns"] = spi_gap_ns
    return options
