"""The Parquet result store: atomic parts that never duplicate a row, an empty dataset, sealed
rows (a flipped byte or an impossible count is never read as data), damaged, copied and foreign
part files (one warning each, repaired by the next writer), and globs that never see a
half-written file."""
import os
import random
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import explore
from explore.dataset.rows import SCHEMA, build_row, failure
from explore.dataset.store import (DAMAGED, STAGING, ResultStore, StoreBusy, part_files,
                                   read_table, scan)

ROOT = Path(__file__).resolve().parents[2]


def rows(spec):
    cands = explore.candidates(explore.load_spec(spec))
    return [build_row(c, "s", {**failure("error", "x"), "elapsed_s": 0.0, "version": "0"})
            for c in cands]


def test_store_writes_atomically_and_never_duplicates(study_file, tmp_path):
    rs = rows(study_file(tmp_path, "six"))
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


# -- a flipped byte never changes what is read ------------------------------------------------

def test_bit_flips_are_detected(tiny_study, tmp_path, copy_of, values_of, quiet_load):
    path = copy_of(tiny_study, tmp_path)
    ref = values_of(explore.load(path))
    part = part_files(path)[0]
    data = part.read_bytes()
    rng = random.Random(7)
    positions = sorted(rng.sample(range(len(data)), min(200, len(data))))
    identical = reported = 0
    for pos in positions:
        flipped = bytearray(data)
        flipped[pos] ^= 1 << rng.randrange(8)
        part.write_bytes(bytes(flipped))
        df, problems = quiet_load(path)
        got = values_of(df)
        if any(part.name in p for p in problems):
            reported += 1
            # what is still returned is exactly what was written
            assert all(got[g] == ref[g] for g in got), f"byte {pos}: different values read"
        else:
            assert got == ref, f"byte {pos}: different values read back without a report"
            identical += 1
    part.write_bytes(data)
    assert identical + reported == len(positions) and reported > 0


def test_rows_no_analysis_produces_are_corruption(tiny_study):
    """A row whose values agree with its digest but that no certified analysis produces (an
    odd count, max_cusps not the maximum) is refused too."""
    from explore.dataset.rows import row_problem
    from explore.dataset.store import _sealed_table
    row = scan(tiny_study[1]).rows[0]
    odd = {**row, "intervals": [dict(iv) for iv in row["intervals"]]}
    odd["intervals"][1]["cusps"] += 1
    assert "odd" in row_problem(_sealed_table([odd]).to_pylist()[0])
    wrong_max = {**row, "max_cusps": row["max_cusps"] + 2}
    assert "max_cusps" in row_problem(_sealed_table([wrong_max]).to_pylist()[0])
    assert row_problem(_sealed_table([row]).to_pylist()[0]) is None


# -- truncated or garbage part files ----------------------------------------------------------

@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_damaged_part_is_one_line_and_recomputed(tiny_study, tmp_path, damage, cli, copy_of,
                                                 values_of, quiet_load):
    spec, ref = tiny_study
    path = copy_of(tiny_study, tmp_path)
    part = part_files(path)[1]
    held = pq.read_table(part).column("geometry_id").to_pylist()
    if damage == "truncate":
        part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])
    else:
        part.write_bytes(os.urandom(part.stat().st_size))
    df, problems = quiet_load(path)
    assert len(df) == 16 - len(held) and len(problems) == 1
    assert problems[0].startswith(f"{part}: damaged") and "recomputes its designs" in problems[0]
    for cmd in (["summary", path], ["top", path]):
        p = cli("explore", *cmd)
        assert p.returncode == 0 and "Traceback" not in p.stderr
        warn = [ln for ln in p.stderr.splitlines() if ln.startswith("explore: warning:")]
        assert len(warn) == 1 and str(part) in warn[0]
    p = cli("explore", "run", spec, "--results", path.parent, "--no-progress")
    assert p.returncode == 0, p.stderr
    assert f"{part}: damaged" in p.stderr and f"moved to {DAMAGED}/" in p.stderr
    assert f"{len(held)} computed now" in p.stdout
    assert (path / DAMAGED / part.name).exists()
    df, problems = quiet_load(path)
    assert not problems and values_of(df) == values_of(explore.load(ref))


# -- copied parts and foreign files -----------------------------------------------------------

def test_copied_part_and_foreign_file_are_reported(tiny_study, tmp_path, cli, copy_of,
                                                   quiet_load):
    path = copy_of(tiny_study, tmp_path)
    first = part_files(path)[0]
    copy = path / "part-000099-0badc0de.parquet"
    shutil.copy(first, copy)
    pq.write_table(pq.read_table(first).drop_columns(["row_digest"]).slice(0, 2),
                   path / "notes.parquet")
    df, problems = quiet_load(path)
    assert len(df) == 16 and df["geometry_id"].is_unique
    kinds = sorted(p.split(": ")[1].split(" ")[0] for p in problems)
    assert kinds == ["duplicate", "foreign"], problems
    p = cli("explore", "summary", path)
    assert p.returncode == 0 and "16 geometries" in p.stdout
    assert len([ln for ln in p.stderr.splitlines() if ln.startswith("explore: warning:")]) == 2
    with ResultStore(path) as store:                # the writer removes the copy
        assert any("duplicate rows removed" in r for r in store.repairs)
    assert not copy.exists()


# -- a glob of the dataset never sees a half-written file -------------------------------------

def test_duckdb_glob_after_a_kill(tiny_study, tmp_path, copy_of):
    duckdb = pytest.importorskip("duckdb")
    path = copy_of(tiny_study, tmp_path)
    # what a writer killed mid-batch leaves behind
    (path / STAGING).mkdir(exist_ok=True)
    (path / STAGING / "0123abcd.parquet").write_bytes(b"PAR1 half a file")
    query = f"SELECT count(*) FROM read_parquet('{path}/*.parquet')"
    n = duckdb.connect().execute(query).fetchall()[0][0]
    assert n == 16
    assert "_staging" in (ROOT / "results" / "README.md").read_text()
