"""`hexwire edge --record DIR`: the edge records at the source what it sends and what it takes."""

import subprocess
import sys
import time

from hexwire import schemas
from hexwire.record.recording import load
from hexwire.zsession import open_session
from hexwire.maze import MAZES_DIR

from zenoh_helpers import use_private_hub, wait_for

MAZE = MAZES_DIR / "corridor.maze"
HEXWIRE = [sys.executable, "-m", "hexwire.cli"]


def test_edge_records_its_outputs_and_inputs(tmp_path, monkeypatch):
    use_private_hub(monkeypatch)
    spi_dir, rec_dir = tmp_path / "spi", tmp_path / "rec"
    session = open_session()
    sim = subprocess.Popen(HEXWIRE + ["sim", "--maze", str(MAZE), "--spi-dir", str(spi_dir), "--duration", "30"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (spi_dir / "spi1.0.sock").exists() or sim.poll() is not None, timeout=20, what="sim sockets")
        proc = subprocess.Popen(HEXWIRE + ["edge", "--bus", "sim", "--spi-dir", str(spi_dir), "--no-button",
                                           "--duration", "4", "--record", str(rec_dir)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: list(session.liveliness().get("hex/hex1/alive/edge/*", timeout=0.5)), timeout=20, what="edge")
        pub = session.declare_publisher(schemas.key("cmd_walk", "hex1"))
        for i in range(10):
            pub.put(schemas.canonical_json({"stamp_ns": i, "seq": i, "x": 0.0, "y": 0.0, "rotation": 0.0,
                                            "source": "console"}))
            time.sleep(0.05)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
    finally:
        sim.terminate()
        sim.wait(10)
        session.close()
    files = sorted(rec_dir.glob("*.mcap"))
    assert len(files) == 1
    rec = load(str(files[0]))  # finished cleanly: it has its summary
    names = {r.name for r in rec.records}
    assert {"sensor_ranges", "spi_frame", "mode", "cmd_walk"} <= names
    walks = [r.message for r in rec.records if r.name == "cmd_walk"]
    assert [w["seq"] for w in walks] == list(range(10))
    assert rec.metadata["hexwire"]["source"] == "hexwire edge --record"
