"""The virtual SPI bus's names (DESIGN.md): where `hexwire sim` serves each unit's socket and where
`hexwire edge --bus sim` looks for it. One socket per unit, named after the unit's bus and chip
select on the robot (robot.json edge.spi_devices), so spi0.0.sock is the motor unit, as /dev/spidev0.0
is on the Pi."""

from __future__ import annotations

import tempfile
from pathlib import Path

from hexwire import schemas


def default_spi_dir() -> str:
    return str(Path(tempfile.gettempdir()) / "hexwire-sim")


def spi_device(unit: str) -> tuple[int, int]:
    """(bus, chip select) of a unit, e.g. motor -> (0, 0)."""
    bus, cs = schemas.robot()["edge"]["spi_devices"][unit]
    return int(bus), int(cs)


def socket_name(unit: str) -> str:
    bus, cs = spi_device(unit)
    return f"spi{bus}.{cs}.sock"


def socket_path(spi_dir: str | Path, unit: str) -> Path:
    return Path(spi_dir) / socket_name(unit)
