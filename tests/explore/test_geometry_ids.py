"""Geometry ids are a stored contract: every dataset row, search trial and claim is keyed by
them, so a change in the canonical text of a design (or in a sampler) would orphan every
existing dataset.  These ids were computed by the code that wrote today's datasets and are
pinned here: the first designs of every committed study file, the seeds of the search file,
the first nodes of the map files, and a design whose exact decimals are longer than cuspcore's
40-place display limit."""
from fractions import Fraction as F
from itertools import islice
from pathlib import Path

import pytest

from explore import load_spec
from explore.search.spec import load_search
from explore.study.design import exact_str, geometry_id, iter_candidates

STUDIES = Path(__file__).resolve().parents[2] / "studies"

FIRST_IDS = {
    "many_cusps.toml": ["a491857effd4c27b", "7dd0926407f2b33b", "e650737b417d927c",
                        "0c32acaa2c6831b4", "331b1b12dd5fb958", "70f425460c69b134"],
    "paper.toml": ["04cd723ee0c56c20", "6e123b07055678ab"],
    "quickstart.toml": ["44bb7ade21249813", "073d2e4af86a71f5", "daf19c4f5ee7efa6",
                        "807cdd1b3d1e93e3", "eb76d5e60a3c0e4e", "6e4dce53a243e3d0"],
}
SEED_IDS = [("4097c28457dd523d", "676709de65194421"), ("72b5dbf00fa5cb53", "17671969eba83b81")]
# the hunt's seeds: the two 14-cusp designs, then the two 12-cusp designs of SEED_IDS again
HUNT_SEED_IDS = [("76aff3f2f238da9d", "f6aa9f542066ec86"), ("4f461eff342d7447", "d3d2a12100a05449"),
                 *SEED_IDS]
# the second stage's seeds, the scale fixed (A2x = 10): the first stage's best, the two 14s
SCALED_SEED_IDS = [("cb83bc0f2b5baa7b", "901ae2e78b49e342"),
                   ("0a1373656f330008", "1244ada1a2f17c74"),
                   ("ccd3c077bdbf3345", "964781c8393f70dc")]


MAP_IDS = {"map_paper.toml": ["91b15b62f3a62508", "105f4879fa8004ee", "598648af9f032d19"],
           "map_record14.toml": ["ef04e9a4cee333f8", "18ce4ed448667f4d", "93928fbf10cd41cb"]}


def test_every_study_file_is_pinned():
    tables = {p.name: set(load_spec(p).tables) for p in STUDIES.glob("*.toml")}
    assert {n for n, t in tables.items() if not t} == set(FIRST_IDS)
    assert {n for n, t in tables.items() if "search" in t} == {"search_many_cusps.toml",
                                                                "hunt16.toml",
                                                                "hunt16_scaled.toml"}
    assert {n for n, t in tables.items() if "map" in t} == set(MAP_IDS)


@pytest.mark.parametrize("name", sorted(MAP_IDS))
def test_first_node_ids_of_the_map_files(name):
    from explore.map.run import Lattice
    from explore.map.spec import load_map
    m = load_map(STUDIES / name)
    lattice = Lattice(m)
    assert [lattice.candidate(i, 0).geometry_id for i in (0, m.coarse, 2 * m.coarse)] == \
        MAP_IDS[name]


@pytest.mark.parametrize("name", sorted(FIRST_IDS))
def test_first_design_ids_of_the_study_files(name):
    spec = load_spec(STUDIES / name)
    got = [c.geometry_id for c in islice(iter_candidates(spec), len(FIRST_IDS[name]))]
    assert got == FIRST_IDS[name]


@pytest.mark.parametrize("name, ids", [("search_many_cusps.toml", SEED_IDS),
                                       ("hunt16.toml", HUNT_SEED_IDS),
                                       ("hunt16_scaled.toml", SCALED_SEED_IDS)])
def test_seed_ids_of_the_search_files(name, ids):
    search = load_search(STUDIES / name)
    assert [(geometry_id(s, 1), geometry_id(s, -1)) for s in search.seeds] == ids


def test_long_decimals_keep_their_decimal_text():
    v = {"A2x": F(1, 2 ** 50) + 7, "A3x": F(-3, 8), "A3y": F(1, 3), "d1": F(11, 10), "d2": F(2),
         "d3": F(3, 2)}
    assert exact_str(v["A2x"]) == "7.00000000000000088817841970012523233890533447265625"
    assert (geometry_id(v, 1), geometry_id(v, -1)) == ("95f6ddf0f11865ee", "12f7b46ef6f23bf8")
    # equal exact values have one text: 15.9 and 15.90, 1/2 and 0.5
    assert exact_str(F("15.90")) == "15.9" and exact_str(F(1, 2)) == "0.5"
