"""Families of designs: how the DV points move along a segment of designs, and where the count
ladder changes (docs/design.md section 9).

* ``system``: the DV system along the segment p(t) = p0 + t dp, exact in Q[x, y, c, s, b, b3x, t];
* ``local``: the local system G_k of one DV point in floats (the minor, a polished point);
* ``sensitivity``: d rho1* / dp of every DV point (implicit function theorem, floats);
* ``tracking``: float continuation of the DV points in t, guessing events;
* ``events``: Krawczyk certificates of swaps and folds (exact enclosures of t*);
* ``assemble``: ``family(g0, g1)``, the events and segments with their exact ladders.
"""
from .assemble import GUARANTEE, Event, Family, Segment, family, family_table
from .events import EventCertificate, certify_fold, certify_swap
from .sensitivity import Sensitivity, sensitivities
from .system import PARAMS, SEG_VARIABLES, SegmentSystem, design_vector
from .tracking import EventGuess, TrackedPoint, Tracking, track

__all__ = ["family", "family_table", "Family", "Event", "Segment", "GUARANTEE", "sensitivities",
           "Sensitivity", "track", "TrackedPoint", "Tracking", "EventGuess", "SegmentSystem",
           "design_vector", "PARAMS", "SEG_VARIABLES", "EventCertificate", "certify_swap",
           "certify_fold"]
