"""The search space of a search: the study's exact decimal grid, as optuna distributions.

A parameter with a ``range`` is an integer index k on the grid of the study's ``decimals``
(value k / 10^decimals); one with ``values`` is a categorical over its exact values.  Optuna's
numbers never become geometries: a trial's parameters are integers or exact strings, mapped to
exact Fractions here.  Fixed parameters are not part of the space.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import ceil, floor

from optuna.distributions import BaseDistribution, CategoricalDistribution, IntDistribution

from ..study.design import exact_str, violation
from ..study.spec import FIELDS, StudySpec

__all__ = ["SearchSpace"]


@dataclass(frozen=True)
class SearchSpace:
    """The grid of ``spec``: ``distributions()`` for optuna, ``values(params)`` back to exact
    designs, ``params(values)`` (None when a design is off the grid or out of range)."""
    spec: StudySpec

    @property
    def scale(self) -> int:
        return 10 ** self.spec.decimals

    def bounds(self, name: str) -> tuple[int, int]:
        """Grid indices [k0, k1] of a range parameter."""
        lo, hi = self.spec.params[name].range
        return ceil(lo * self.scale), floor(hi * self.scale)

    def distributions(self) -> dict[str, BaseDistribution]:
        out = {}
        for p in self.spec.varying:
            if p.kind == "range":
                out[p.name] = IntDistribution(*self.bounds(p.name))
            else:
                out[p.name] = CategoricalDistribution([exact_str(v) for v in p.values])
        return out

    def values(self, params: dict) -> dict[str, Fraction]:
        """The exact design of a trial's parameters (fixed parameters included)."""
        out = {}
        for f in FIELDS:
            p = self.spec.params[f]
            if p.kind == "fixed":
                out[f] = p.value
            elif p.kind == "range":
                out[f] = Fraction(int(params[f]), self.scale)
            else:
                out[f] = Fraction(params[f])
        return out

    def params(self, values: dict[str, Fraction]) -> dict | None:
        """The trial parameters of an exact design, or None if it is not a point of the grid."""
        out = {}
        for f in FIELDS:
            p, v = self.spec.params[f], Fraction(values[f])
            if p.kind == "fixed":
                if v != p.value:
                    return None
            elif p.kind == "range":
                k = v * self.scale
                k0, k1 = self.bounds(f)
                if k.denominator != 1 or not k0 <= k <= k1:
                    return None
                out[f] = int(k)
            else:
                if v not in p.values:
                    return None
                out[f] = exact_str(v)
        return out

    def nearest(self, values: dict[str, Fraction]) -> dict | None:
        """The parameters of the grid point nearest to a design (each coordinate rounded and
        clipped to its range; a categorical must match one of its values)."""
        out = {}
        for f in FIELDS:
            p, v = self.spec.params[f], Fraction(values[f])
            if p.kind == "range":
                k0, k1 = self.bounds(f)
                out[f] = min(max(round(v * self.scale), k0), k1)
            elif p.kind == "values":
                if v not in p.values:
                    return None
                out[f] = exact_str(v)
        return out

    def violation(self, values: dict[str, Fraction]) -> str | None:
        """The study constraint the design breaks, or None."""
        return violation(values, self.spec)

    def canonical(self, values: dict[str, Fraction]) -> dict[str, Fraction]:
        """The same robots in the space's preferred form: when both orientations are searched
        together, a design with A3y < 0 is the mirror (A3y -> -A3y, sigma -> -sigma) of the one
        with -A3y, which is used when it is in the space (the counts are the same)."""
        if len(self.spec.sigmas) == 2 and values["A3y"] < 0:
            mirrored = {**values, "A3y": -values["A3y"]}
            if self.params(mirrored) is not None:
                return mirrored
        return values
