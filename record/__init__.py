"""hexwire.record: every message to MCAP, on the robot (`hexwire edge --record`) and on a laptop
(`hexwire record`) alike.

- mcap_log.py: the MCAP writer (one channel per key, its JSON schema, refused payloads kept raw)
- journal.py, recover.py: the side journal that a crash leaves behind, and merging it back
- recording.py: reading a recording back (what replay, tune and view take)
- recorder.py: the recorder node and `hexwire record`
- ownfiles.py, budget.py: the recorder's own files of its folder, and its disk budget
- serve.py, pull.py: its closed files served over zenoh, and `hexwire record pull`
- gaps.py: gap marks in the file where messages may be missing"""
