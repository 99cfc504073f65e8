"""`hexwire view`: a recording or the live robot in rerun (entities.py: what to draw, pure; rerun_log.py: drawing it; cli.py)."""
