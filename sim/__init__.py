"""The simulator: the robot in a maze with both firmwares in the loop (hexwire.sim).

`Simulator` is the in-process fast mode; `hexwire sim` (sim/cli.py) serves it on the virtual SPI
bus in real time.

`Simulator` and `SimError` are loaded on first use (PEP 562), so importing the package for its
maze names (re-exported from hexwire.maze, where the console and the recorder read the maze files
without the simulator) does not load the simulator and numpy (the Pi's memory, and an install
without the laptop extra)."""

import importlib

from hexwire.maze import Maze, MazeError
from hexwire.maze import load as load_maze
from hexwire.maze import parse as parse_maze

__all__ = ["Maze", "MazeError", "SimError", "Simulator", "load_maze", "parse_maze"]


def __getattr__(name: str):
    if name in ("Simulator", "SimError"):
        return getattr(importlib.import_module(f"{__name__}.simulator"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
