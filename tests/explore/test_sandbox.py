"""The sandbox that runs each analysis: values and exceptions come back, crashes become
outcomes, the hard timeout kills the child's whole process group (no orphans)."""
import os
import signal
import subprocess
import time

from explore.engine.sandbox import call_in_child


def add(a, b):
    return a + b


def boom():
    raise ZeroDivisionError("nope")


def segv():
    os.kill(os.getpid(), signal.SIGSEGV)


def spawn_and_hang(pidfile):
    p = subprocess.Popen(["sleep", "1000"])
    with open(pidfile, "w") as fh:
        fh.write(str(p.pid))
    time.sleep(1000)


def test_sandbox_outcomes(tmp_path):
    assert call_in_child(add, 2, 3, timeout=10).value == 5
    out = call_in_child(boom, timeout=10)
    assert out.kind == "raised" and out.value == "ZeroDivisionError: nope"
    out = call_in_child(segv)
    assert out.kind == "crashed" and "signal 11" in out.value
    out = call_in_child(os._exit, 4)
    assert out.kind == "crashed" and "status 4" in out.value


def test_sandbox_timeout_kills_the_whole_group(tmp_path):
    pidfile = tmp_path / "pid"
    out = call_in_child(spawn_and_hang, str(pidfile), timeout=1.0)
    assert out.kind == "timeout" and out.elapsed >= 1.0       # killed at the limit, not before
    grandchild = int(pidfile.read_text())
    time.sleep(0.2)
    try:
        state = open(f"/proc/{grandchild}/stat").read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        state = "gone"
    assert state in ("gone", "Z")
