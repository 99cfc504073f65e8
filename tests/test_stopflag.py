"""StopFlag: the stop request signal handlers set (never a lock, so a second signal inside the
first handler cannot deadlock), and nodes that exit however many SIGTERMs arrive at once."""

import os
import signal
import subprocess
import sys
import threading
import time

from hexwire.stopflag import StopFlag

from zenoh_helpers import free_port


def test_set_from_a_nested_signal_handler_and_every_waiter_wakes():
    flag = StopFlag()
    depth = []

    def handler(signum, frame):
        depth.append(len(depth))
        if len(depth) < 5:
            os.kill(os.getpid(), signal.SIGUSR1)  # lands while this handler runs
        flag.set(signum, frame)

    old = signal.signal(signal.SIGUSR1, handler)
    try:
        woke = []
        waiters = [threading.Thread(target=lambda: woke.append(flag.wait(5))) for _ in range(3)]
        for w in waiters:
            w.start()
        os.kill(os.getpid(), signal.SIGUSR1)
        for _ in range(100):
            if len(depth) >= 5:
                break
            time.sleep(0.01)
        for w in waiters:
            w.join(5)
    finally:
        signal.signal(signal.SIGUSR1, old)
    assert len(depth) == 5 and flag.is_set() and woke == [True, True, True]
    assert StopFlag().wait(0.01) is False


def test_a_node_exits_under_a_burst_of_sigterms(tmp_path):
    env = dict(os.environ, HEXWIRE_ZENOH_PORT=str(free_port()))
    proc = subprocess.Popen([sys.executable, "-m", "hexwire.cli", "brain"], stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert "brain" in proc.stderr.readline()  # up: its first log line
        for _ in range(50):
            proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
