"""The sandbox (hard timeout, crash isolation, no orphans) and the atomic Parquet store."""
import os
import signal
import subprocess
import time

import pyarrow.parquet as pq
import pytest

import explore
from explore.dataset.rows import SCHEMA, build_row, failure
from explore.engine.sandbox import call_in_child
from explore.dataset.store import ResultStore, StoreBusy, part_files, read_table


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
    t0 = time.monotonic()
    out = call_in_child(spawn_and_hang, str(pidfile), timeout=1.0)
    assert out.kind == "timeout" and 1.0 <= out.elapsed < 3 and time.monotonic() - t0 < 3
    grandchild = int(pidfile.read_text())
    time.sleep(0.2)
    try:
        state = open(f"/proc/{grandchild}/stat").read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        state = "gone"
    assert state in ("gone", "Z")


def rows(spec_text, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(spec_text)
    cands = explore.candidates(explore.load_spec(f))
    return [build_row(c, "s", {**failure("error", "x"), "elapsed_s": 0.0, "version": "0"})
            for c in cands]


SPEC = ('name = "s"\nn = 6\ndecimals = 1\nseed = 1\n[params]\nA2x = { range = [5, 8] }\n'
        'A3x = 0\nA3y = 5\nd1 = 4\nd2 = 4\nd3 = 4\n')


def test_store_writes_atomically_and_never_duplicates(tmp_path):
    rs = rows(SPEC, tmp_path)
    path = tmp_path / "res"
    with ResultStore(path) as store:
        assert store.write(rs[:4]) is not None
        assert store.write(rs[2:4]) is None                  # all stored already
        store.write(rs[3:] + rs[5:])                         # repeats inside a batch too
        with pytest.raises(StoreBusy):
            ResultStore(path).__enter__()
    (path / ".tmp-deadbeef.parquet").write_bytes(b"PAR1 half a file")   # a killed writer's
    table = pq.read_table(path)                              # readers skip hidden files
    assert table.num_rows == 6 and len(set(table.column("geometry_id").to_pylist())) == 6
    assert read_table(path).schema.equals(SCHEMA)
    assert [p.name[:11] for p in part_files(path)] == ["part-000000", "part-000001"]
    with ResultStore(path) as store:                         # a new writer cleans up, resumes
        assert not list(path.glob(".tmp-*")) and len(store.ids) == 6
        store.write(rs[:1])
    assert read_table(path).num_rows == 6


def test_empty_dataset_loads(tmp_path):
    with ResultStore(tmp_path / "e"):
        pass
    df = explore.load(tmp_path / "e")
    assert df.empty and list(df.columns) == SCHEMA.names
    with pytest.raises(FileNotFoundError):
        explore.load(tmp_path / "missing")
