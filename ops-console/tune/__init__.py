"""`hexwire tune`: the corridor PID as a closed loop in python-control (model.py: the plant fitted from recordings; loop.py: the loops; cli.py)."""
