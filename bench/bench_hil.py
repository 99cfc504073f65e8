"""Hardware in the loop: both AVR images (build/firmware/*.elf) under simavr with the SPI master at
25 kHz (firmware/hil/spi_isr_cycles), the SPI interrupt in cycles per unit. Prints figures; the
budget check is tests/test_avr_spi_budget.py.

    .venv/bin/python bench/bench_hil.py [--rounds 8]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
UNITS = {"sensor": 8_000_000, "motor": 16_000_000}


def figures(unit: str, rounds: int) -> dict[str, list[str]]:
    out = subprocess.run(
        [str(ROOT / "build" / "hil" / "spi_isr_cycles"), str(ROOT / "build" / "firmware" / f"{unit}.elf"),
         str(UNITS[unit]), str(ROOT / "schemas" / "vectors" / "frames.txt"), str(rounds)],
        check=True, capture_output=True, text=True).stdout
    return {w[0]: w[1:] for w in (line.split() for line in out.splitlines()) if w and w[0] != "miso"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=8, help="rounds of the vector transactions per form")
    args = ap.parse_args(argv)
    subprocess.run(["make", "-s", "build/hil/spi_isr_cycles", "build/firmware/sensor.elf", "build/firmware/motor.elf"],
                   cwd=ROOT, check=True)
    print(f"{'unit':7} {'MHz':>4} {'bytes':>6} {'budget':>6} {'entry->SPDR worst/median':>25} "
          f"{'arrival->SPDR worst':>20} {'entry->RETI worst':>18} {'margin min':>10} {'late':>5}  worst byte")
    for unit, f_cpu in UNITS.items():
        k = figures(unit, args.rounds)
        print(f"{unit:7} {f_cpu // 1_000_000:4} {k['bytes'][0]:>6} {k['unit'][8]:>6} "
              f"{k['entry_to_spdr'][1] + ' / ' + k['entry_to_spdr'][3]:>25} {k['arrival_to_spdr'][1]:>20} "
              f"{k['entry_to_reti'][1]:>18} {k['margin_min'][0]:>10} {k['late'][0]:>5}  {' '.join(k['worst_byte'])}")
    print("cycles; budget: a byte's last SCK edge to the next byte's first sampling edge (half an SCK period)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
