"""`hexwire run`: the supervisor that starts the simulator, edge, brain, recorder and console (supervisor.py)."""
