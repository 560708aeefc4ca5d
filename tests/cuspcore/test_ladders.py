"""Ladders by arithmetic (cuspcore.family.ladders): the ladder after swaps, deaths and births
computed by hand from Count(rho1) = c_0 + the crossings below rho1, and the events that do not
fit refused by name."""
import re

import pytest

from cuspcore.family.ladders import SINGULAR_PAIRS, Change, Inconsistent, counts_of, replay

# four DV points at t = 0: births at a and c, deaths at b and d (counts 0 2 0 2 0)
ORDER = ["a", "b", "c", "d"]
STEPS = {"a": 2, "b": -2, "c": 2, "d": -2}


def test_a_swap_of_a_death_and_a_birth_opens_max_plus_two():
    # b (death) and c (birth) exchange: a c b d, counts 0 2 4 2 0
    ladders = replay(0, ORDER, STEPS, [Change("swap", ("b", "c"))])
    assert ladders == [(0, 2, 0, 2, 0), (0, 2, 4, 2, 0)]


def test_deaths_and_births_remove_and_insert_adjacent_pairs():
    changes = [Change("death", ("c", "d")),               # a b: 0 2 0
               Change("birth", ("e", "f"), after="a"),     # a e f b: 0 2 4 2 0
               Change("birth", ("g", "h"), after=None)]    # g h a e f b: 0 2 0 2 4 2 0
    assert replay(0, ORDER, STEPS, changes) == [
        (0, 2, 0, 2, 0), (0, 2, 0), (0, 2, 4, 2, 0), (0, 2, 0, 2, 4, 2, 0)]
    assert counts_of(4, ["x"], {"x": -2}) == (4, 2)


@pytest.mark.parametrize("change, words", [
    (Change("swap", ("a", "c")), "not adjacent"),
    (Change("swap", ("a", "z")), "not both alive"),
    (Change("death", ("b", "c")), "not an adjacent pair with crossings (2, -2)"),  # a dip
    (Change("death", ("a", "c")), "not an adjacent"),
    (Change("twist", ("a", "b")), "unknown kind"),
])
def test_an_event_that_does_not_fit_is_refused_by_name(change, words):
    with pytest.raises(Inconsistent, match=f"event 1: .*{re.escape(words)}"):
        replay(0, ORDER, STEPS, [change])


def test_a_dip_dies_and_is_born_at_a_singular_point_of_the_cusp_curve():
    """At a singular point of the cusp curve the pair may be a maximum below a minimum (a dip
    of the count between them): b c (-2, +2) removed, and a dip born with one crossing known
    (the other its opposite); a fold's pair must still be (+2, -2)."""
    ladders = replay(0, ORDER, {**STEPS, "y": -2}, [
        Change("death", ("b", "c"), pairs=SINGULAR_PAIRS),
        Change("birth", ("x", "y"), after="a", pairs=SINGULAR_PAIRS)])
    assert ladders[1] == (0, 2, 0)                    # a d
    assert ladders[2] == (0, 2, 4, 2, 0)              # a x y d, x +2: the opposite of y's
    dip = replay(0, ORDER, {**STEPS, "y": 2}, [Change("birth", ("x", "y"), after="a",
                                                      pairs=SINGULAR_PAIRS)])
    assert dip[1] == (0, 2, 0, 2, 0, 2, 0)            # a x y b c d, x -2 y +2
    with pytest.raises(Inconsistent, match="neither crossing known"):
        replay(0, ORDER, STEPS, [Change("birth", ("x", "y"), pairs=SINGULAR_PAIRS)])
    with pytest.raises(Inconsistent, match=r"not \(2, -2\)"):
        replay(0, ORDER, {**STEPS, "y": 2}, [Change("birth", ("x", "y"), after="a")])
