"""hexwire/shutdown.py: a node's closing steps run in order, a failing one does not stop the rest,
and a hanging one (zenoh's close waiting on a router that is gone) ends the process within the
deadline, naming the step."""

import subprocess
import sys
import textwrap
import time


def run(body: str) -> tuple[subprocess.CompletedProcess, float]:
    code = textwrap.dedent("""
        import threading, time
        from hexwire.shutdown import close_all
        done = []
    """) + textwrap.dedent(body) + "\nprint('after', done, flush=True)\n"
    t = time.monotonic()
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    return p, time.monotonic() - t


def test_steps_run_in_order_and_a_failing_one_does_not_keep_the_rest_from_running():
    p, _ = run("""
        def bad():
            raise RuntimeError("the link is gone")
        close_all("test", [("first", lambda: done.append(1)), ("the bad one", bad), ("last", lambda: done.append(3))])
    """)
    assert p.returncode == 0, p.stderr
    assert "after [1, 3]" in p.stdout
    assert "hexwire test: the bad one failed while stopping: the link is gone" in p.stderr


def test_a_hanging_step_ends_the_process_within_the_deadline_and_is_named():
    p, took = run("""
        close_all("test", [("quick", lambda: done.append(1)), ("the zenoh session's close", threading.Event().wait)],
                  deadline_s=1.0)
    """)
    assert p.returncode == 0, p.stderr
    assert "after" not in p.stdout  # nothing after the stop runs
    assert "hexwire test: the zenoh session's close did not finish within 1 s of the stop; exiting without it" in p.stderr
    assert took < 10, took
