"""hexwire.record: every message to MCAP, on the robot (`hexwire edge --record`) and on a laptop
(`hexwire record`) alike.

- mcap_log.py: the MCAP writer (one channel per key, its JSON schema, refused payloads kept raw)
- journal.py, recover.py: the side journal that a crash leaves behind, and merging it back
- recording.py: reading a recording back (what replay, tune and view take)
- recorder.py: the recorder node and `hexwire record`"""
