"""`hexwire replay`: a recording through the brain's pure core, compared output by output (core.py; cli.py)."""
