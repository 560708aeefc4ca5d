"""SIGTERM in the middle of an msolve call: the command ends with 130, msolve is gone and no
temporary directory is left behind (issue 21, item 6)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# 28-digit values: the DV msolve call alone takes ~20 s, so the signal lands inside it
SLOW = ["--A2x", "15.91000000000000000000000001", "--A3x", "0", "--A3y", "10",
        "--d1", "17.04", "--d2", "16.54", "--d3", "20.84"]


def _msolve_children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def test_sigterm_inside_msolve_leaves_nothing_behind(tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "cuspcore", "analyze", *SLOW, "--workers",
                             "1"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob("cuspcore-msolve-*/in.ms")):     # msolve has its input
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.5)
    children = _msolve_children(proc.pid)
    assert children, "msolve should be running"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip() == "cuspcore: interrupted"
    assert list(tmp_path.iterdir()) == []
    for pid in children:
        assert not Path(f"/proc/{pid}").exists() or \
            Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"


def test_a_family_to_a_degenerate_design_is_refused_at_once(tmp_path):
    """d1 = 4 makes the platform similar to the base: found exactly on the segment (an end,
    or crossed half-way), refused in one line (exit 3) before any analysis or tracking; a time
    limit ends a family in time (exit 3)."""
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    start = "A2x=8,A3x=0,A3y=6,d1=4.2,d2=5,d3=3"
    similar = "A2x=8,A3x=0,A3y=6,d1=4,d2=5,d3=3"
    beyond = "A2x=8,A3x=0,A3y=6,d1=3.8,d2=5,d3=3"
    for ends, words in (([start, similar], "the end design (t = 1)"),
                        ([similar, start], "the start design (t = 0)"),
                        ([start, beyond], "the design at t = 0.5")):      # crossed half-way
        words += " of the segment has its platform directly similar to its base"
        done = subprocess.run([sys.executable, "-m", "cuspcore", "family", "--from", ends[0],
                               "--to", ends[1]], cwd=ROOT, env=env, capture_output=True,
                              text=True, timeout=120)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 3 and len(lines) == 1, done.stderr
        assert lines[0].startswith(f"cuspcore: cannot certify: {words}")
    done = subprocess.run([sys.executable, "-m", "cuspcore", "family", "--from", "paper",
                           "--to", start.replace("d1=4.2", "d1=4.3"), "--timeout", "0.3"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stderr
    assert "cuspcore: cannot certify: the family exceeded its time limit of 0.3 s" in done.stderr
    assert list(tmp_path.iterdir()) == []
