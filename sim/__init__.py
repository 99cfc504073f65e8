"""The simulator: the robot in a maze with both firmwares in the loop (hexwire.sim).

`Simulator` is the in-process fast mode; `hexwire sim` (sim/cli.py) serves it on the virtual SPI
bus in real time."""

from .maze import Maze, MazeError
from .maze import load as load_maze
from .maze import parse as parse_maze
from .simulator import SimError, Simulator

__all__ = ["Maze", "MazeError", "SimError", "Simulator", "load_maze", "parse_maze"]
