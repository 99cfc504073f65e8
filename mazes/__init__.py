"""The example mazes (*.maze) as package data: `hexwire.mazes` is this folder in a checkout and in
an editable install, its copy in an installed wheel. `hexwire.maze.MAZES_DIR` is its path."""
