"""Reconnection, not restarts (issue 26), over real processes on loopback TLS: a laptop process (brain,
console, recorder) started before the robot is reachable waits for it and says so, works once the robot's router comes up, and
resumes on its own when the router is restarted; a one-shot command gives up after its config's
connect timeout with a clear message. The robot here is a bare router with robot.json5 (the edge's
zenoh config) publishing sensor/ranges at 50 Hz, each stamped with its wall-clock time."""

import json
import signal
import subprocess
import sys
import time
import urllib.request

import pytest

from hexwire.keys.store import Deployment
from hexwire.record.recording import load as load_recording

from secure_helpers import HEXWIRE, Client, Lines, stop
from hexwire.tlsconfig import prepare
from zenoh_helpers import free_port, wait_for

ROUTER = r"""
import itertools, sys, time
from hexwire import schemas
from hexwire.tlsconfig import prepare
from hexwire.zsession import open_prepared
session = open_prepared(prepare(sys.argv[1]))
print("up", time.time_ns(), flush=True)
for seq in itertools.count(int(sys.argv[2])):
    session.put("hex/hex1/sensor/ranges", schemas.canonical_json({"stamp_ns": time.time_ns(), "seq": seq,
                "ir_down": 0.28, "ir_fl": 0.3, "ir_bl": 0.3, "ir_fr": 0.3, "ir_br": 0.3, "lidar": 2.0}))
    time.sleep(0.02)
"""


def link(url: str) -> dict:
    """The console's view of the link to the robot (/api/state)."""
    with urllib.request.urlopen(url + "api/state", timeout=5) as r:
        return json.loads(r.read())["link"]


def router(d, first_seq: int):
    """The router process and the wall-clock time its session was open (ns)."""
    p = subprocess.Popen([sys.executable, "-c", ROUTER, str(d / "robot.json5"), str(first_seq)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    assert line.startswith("up "), p.stderr.read()
    return p, int(line.split()[1])


@pytest.fixture()
def d(tmp_path):
    dep = Deployment(tmp_path / "keys")
    dep.init("hex1", f"tls/127.0.0.1:{free_port()}")
    for name, role in (("op", "operator"), ("br", "brain")):
        dep.issue(name, role)
    return dep.dir


def test_laptop_processes_started_before_the_robot_wait_work_and_resume_after_a_router_restart(d, tmp_path):
    endpoint = Deployment(d).load()["connect"]
    procs = {
        "record": subprocess.Popen(HEXWIRE + ["record", "--zenoh-config", str(d / "op.json5"), "--out", f"{tmp_path}/"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
        "brain": subprocess.Popen(HEXWIRE + ["brain", "--zenoh-config", str(d / "br.json5"), "--node-id", "b1"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True),
        "console": subprocess.Popen(HEXWIRE + ["console", "--zenoh-config", str(d / "op.json5"), "--port", "0"],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True),
    }
    err = {name: Lines(p.stderr) for name, p in procs.items()}
    routers = []
    try:
        for name, p in procs.items():
            err[name].wait_for(f"hexwire {name}: waiting for the robot at {endpoint} ...", proc=p, timeout=30)
        time.sleep(2.0)  # longer than zenoh's own try: still waiting
        assert all(p.poll() is None for p in procs.values()), {n: e.text() for n, e in err.items()}
        assert all(e.text().count("waiting for the robot") == 1 for e in err.values())  # said once
        r1, _ = router(d, 0)
        routers.append(r1)
        for name, p in procs.items():
            err[name].wait_for(f"hexwire {name}: connected to the robot at {endpoint} after", proc=p)
        url = procs["console"].stdout.readline().split()[-1]   # "hexwire console: http://127.0.0.1:PORT/"
        assert url.startswith("http://127.0.0.1:"), url
        wait_for(lambda: (link(url)["newest_age_s"] or 9) < 0.5, timeout=10, what="the console's page live")
        op = Client(prepare(d / "op.json5"))
        try:  # the brain works: its token and its answer to the operator's query
            deadline = time.monotonic() + 15
            while not [r for r in op.session.liveliness().get("hex/hex1/alive/brain/b1", timeout=0.5) if r.ok]:
                assert time.monotonic() < deadline, err["brain"].text()
            assert [r.ok for r in op.session.get("hex/hex1/params/brain", timeout=2.0) if r.ok]
        finally:
            op.close()
        time.sleep(1.0)
        # the router restarted: each client says it lost the robot, and is back on its own
        stop(r1)
        for name, p in procs.items():
            err[name].wait_for("lost the robot at", proc=p)
        time.sleep(1.0)
        r2, up_ns = router(d, 100_000)
        routers.append(r2)
        for name, p in procs.items():
            err[name].wait_for("connected again to the robot at", proc=p, timeout=10)
        wait_for(lambda: link(url)["reconnects"] >= 1 and (link(url)["newest_age_s"] or 9) < 0.5, timeout=5,
                 what="the console's page live again, the reconnect counted")
        time.sleep(1.0)
    finally:
        stop(*routers)
        for p in procs.values():
            p.send_signal(signal.SIGTERM)
        outs = {name: p.communicate(timeout=20)[0] for name, p in procs.items()}
    assert procs["record"].returncode == 0, err["record"].text()
    for e in err.values():
        assert "Traceback" not in e.text(), e.text()
    summary = json.loads(outs["record"].strip().splitlines()[-1])
    records = [r for path in summary["files"] for r in load_recording(path).records if r.key == "hex/hex1/sensor/ranges"]
    first, second = [r.message for r in records if r.message["seq"] < 100_000], \
                    [r.message for r in records if r.message["seq"] >= 100_000]
    assert len(first) >= 25 and len(second) >= 25, (len(first), len(second))
    resumed_s = (second[0]["stamp_ns"] - up_ns) / 1e9  # the first message after the router was up again
    print(f"recorder resumed {resumed_s:.2f} s after the router was back ({endpoint})")
    assert resumed_s < 3.0, resumed_s  # hexwire keys' retry: every 1 s at most


def test_a_one_shot_command_gives_up_after_its_configs_connect_timeout(d):
    """`hexwire stop` waits as long as its config's connect/timeout_ms (10 s as `hexwire keys` writes
    it; 2 s here) for a robot that is not there, says so, and fails with exit code 2."""
    endpoint = Deployment(d).load()["connect"]
    conf = (d / "op.json5").read_text()
    assert '"timeout_ms": 10000' in conf
    (d / "op.json5").write_text(conf.replace('"timeout_ms": 10000', '"timeout_ms": 2000'))
    t0 = time.monotonic()
    r = subprocess.run(HEXWIRE + ["stop", "--zenoh-config", str(d / "op.json5")], capture_output=True, text=True,
                       timeout=60)
    took = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    assert f"hexwire: waiting for the robot at {endpoint} (up to 2 s) ..." in r.stderr, r.stderr
    assert "hexwire stop: cannot open a zenoh session with" in r.stderr, r.stderr
    assert f"no answer from the robot at {endpoint} in 2 s" in r.stderr, r.stderr
    assert 2.0 <= took < 20, took
