"""Only an operator releases the Stop (issue 26), under the secure deployment of `hexwire keys` over
loopback TLS: `hexwire stop` with an operator's certificate engages and releases it; with the
brain's certificate a release is refused whatever source it claims (the brain's own "brain": the
edge's arbiter refuses a release not from an operator's source; "cli": not a source of the brain
role), and an observer's release is refused by its role. Each refusal is counted in edge/stats,
and the Stop stays engaged through all of them."""

import subprocess
import time

import pytest

from hexwire.keys.store import Deployment
from hexwire.tlsconfig import prepare

from secure_helpers import HEXWIRE, Client, start_robot, stop
from zenoh_helpers import free_port


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    d = Deployment(tmp_path_factory.mktemp("keys"))
    d.init("hex1", f"tls/127.0.0.1:{free_port()}")
    for name, role in (("op", "operator"), ("br", "brain"), ("obs", "observer"), ("simulator", "sim")):
        d.issue(name, role)
    sim, edge, op = start_robot(d.dir, tmp_path_factory.mktemp("spi"), duration=120)
    brain = Client(prepare(d.dir / "br.json5"))
    try:
        op.wait_for("sensor/ranges", timeout=20)
        yield d.dir, op, brain
    finally:
        brain.close()
        op.close()
        stop(sim, edge)
    log = edge.stderr.read()
    assert edge.returncode == 0 and "Traceback" not in log, log


def hexwire_stop(config, *args, timeout_s=2.0) -> subprocess.CompletedProcess:
    return subprocess.run(HEXWIRE + ["stop", "--zenoh-config", str(config), "--timeout", str(timeout_s), *args],
                          capture_output=True, text=True, timeout=60)


def refused(op: Client, since: float) -> dict:
    """cmd_stop's refusal counts in the newest edge/stats after `since`."""
    stats = op.wait_for("edge/stats", since=since, timeout=5)
    return {k: v for k, v in stats["errors"].items() if k.startswith("cmd_stop.refused.")}


def test_the_brain_and_an_observer_cannot_release_an_operators_stop_and_the_operator_can(robot):
    d, op, brain = robot
    r = hexwire_stop(d / "op.json5")
    assert r.returncode == 0 and r.stdout.startswith("stopped: "), r.stderr
    before = refused(op, time.monotonic())

    t0 = time.monotonic()
    for seq in range(5):  # the brain's program, with its own source
        brain.put("cmd_stop", {"engaged": False, "source": "brain"}, seq=seq)
        time.sleep(0.05)
    r_brain = hexwire_stop(d / "br.json5", "--release")  # the brain's certificate through `hexwire stop` (source cli)
    r_obs = hexwire_stop(d / "obs.json5", "--release")
    for r in (r_brain, r_obs):
        assert r.returncode != 0 and "no edge daemon confirmed the Stop released" in r.stderr, (r.stdout, r.stderr)
    time.sleep(1.2)  # a whole edge/stats period after the last refused release
    assert all(m["stopped"] for m in op.of("mode", since=t0)), op.of("mode", since=t0)
    after = refused(op, time.monotonic())
    grew = {k: after.get(k, 0) - before.get(k, 0) for k in after}
    assert grew.get("cmd_stop.refused.release_not_operator", 0) >= 5, (before, after)
    assert grew.get("cmd_stop.refused.source_role", 0) >= 1, (before, after)   # the brain claiming "cli"
    assert grew.get("cmd_stop.refused.role", 0) >= 1, (before, after)          # the observer

    t1 = time.monotonic()
    r = hexwire_stop(d / "op.json5", "--release")
    assert r.returncode == 0 and r.stdout.startswith("released: "), r.stderr
    op.wait_for("mode", lambda m: not m["stopped"], since=t1, timeout=3)  # the operator saw it released too
