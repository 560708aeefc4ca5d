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


def test_a_killed_workers_sandbox_directories_are_swept(tmp_path, monkeypatch):
    """A worker killed with SIGKILL cannot remove its ``explore-<pid>-*`` directory; the next
    process that runs a sandbox removes those whose process is gone, not a live one's."""
    import subprocess
    import tempfile

    from explore.engine import sandbox
    dead = subprocess.Popen(["true"])
    dead.wait()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(sandbox, "_swept", False)
    orphan = tmp_path / f"explore-{dead.pid}-abc"
    (orphan / "cuspcore-msolve-x").mkdir(parents=True)
    alive = tmp_path / f"explore-{os.getpid()}-def"
    alive.mkdir()
    other = tmp_path / "explore-pg-xyz"           # not a sandbox directory
    other.mkdir()
    assert call_in_child(int, "7").value == 7
    assert not orphan.exists() and alive.is_dir() and other.is_dir()
    # the call's own directory is gone too: only the planted live one is left
    assert [p.name for p in tmp_path.glob(f"explore-{os.getpid()}-*")] == [alive.name]
