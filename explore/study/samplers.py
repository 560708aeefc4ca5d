"""Points of the unit hypercube [0, 1)^d: random, Sobol, Latin hypercube, grid (numpy only).

Every generator is deterministic for a given seed.  ``unit_chunks`` yields successive blocks
of points forever (the caller stops when it has enough accepted designs); random and Sobol
streams are prefix-stable (a larger n keeps the first points), Latin hypercube blocks are each
stratified over the requested size.
"""
from __future__ import annotations

from itertools import product
from typing import Iterator

import numpy as np

__all__ = ["unit_chunks", "sobol_points", "latin_points", "grid_levels", "grid_indices",
           "MAX_DIM"]

CHUNK = 1024
BITS = 32
# Joe & Kuo (2008), new-joe-kuo-6.21201: (degree s, coefficients a, initial m_1..m_s) for
# dimensions 2..6; dimension 1 is the van der Corput sequence.  Six geometry fields at most.
_JOE_KUO = [(1, 0, (1,)), (2, 1, (1, 3)), (3, 1, (1, 3, 1)), (3, 2, (1, 1, 1)),
            (4, 1, (1, 1, 3, 3))]
MAX_DIM = 1 + len(_JOE_KUO)


def _directions(d: int) -> np.ndarray:
    """Direction numbers v[j, k] (as BITS-bit integers) for dimensions j < d."""
    v = np.zeros((d, BITS), dtype=np.uint64)
    for k in range(BITS):
        v[0, k] = 1 << (BITS - 1 - k)
    for j in range(1, d):
        s, a, m = _JOE_KUO[j - 1]
        mm = list(m)
        for k in range(s, BITS):
            new = mm[k - s] ^ (mm[k - s] << s)
            for i in range(1, s):
                if (a >> (s - 1 - i)) & 1:
                    new ^= mm[k - i] << i
            mm.append(new)
        for k in range(BITS):
            v[j, k] = mm[k] << (BITS - 1 - k)
    return v


def sobol_points(start: int, count: int, d: int, seed: int | None) -> np.ndarray:
    """Sobol points of indices start..start+count-1 in [0, 1)^d.  With a seed, a random
    digital shift (XOR) is applied: it keeps every (t, m, s)-net property of the sequence."""
    if d > MAX_DIM:
        raise ValueError(f"sobol: at most {MAX_DIM} dimensions")
    out = np.zeros((count, d))
    if d == 0 or count == 0:
        return out
    v = _directions(d)
    shift = (np.zeros(d, dtype=np.uint64) if seed is None else
             np.random.default_rng([seed, 0x5EED]).integers(0, 1 << BITS, d, dtype=np.uint64))
    idx = np.arange(start, start + count, dtype=np.uint64)
    gray = idx ^ (idx >> np.uint64(1))
    x = np.zeros((count, d), dtype=np.uint64)
    for k in range(BITS):
        bit = ((gray >> np.uint64(k)) & np.uint64(1)).astype(bool)
        x[bit] ^= v[:, k]
    x ^= shift
    return x.astype(np.float64) / float(1 << BITS)


def latin_points(count: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """A Latin hypercube of ``count`` points: in each dimension every one of the ``count``
    equal strata holds exactly one point (jittered inside it)."""
    u = rng.random((count, d))
    perms = np.column_stack([rng.permutation(count) for _ in range(d)]) if d else \
        np.zeros((count, 0))
    return (perms + u) / count


def unit_chunks(sampler: str, d: int, n: int, seed: int) -> Iterator[np.ndarray]:
    """Blocks of points in [0, 1)^d for the random, sobol or latin sampler, endlessly."""
    if sampler == "random":
        rng = np.random.default_rng(seed)
        while True:
            yield rng.random((CHUNK, d))
    elif sampler == "sobol":
        start = 0
        while True:
            yield sobol_points(start, CHUNK, d, seed)
            start += CHUNK
    elif sampler == "latin":
        rng = np.random.default_rng(seed)
        while True:   # the first block is the n-point hypercube; later ones refill rejections
            yield latin_points(max(n, 1), d, rng)
    else:
        raise ValueError(f"unit_chunks: no stream for sampler {sampler!r}")


def grid_levels(n_levels: list[int], budget: int | None) -> list[int]:
    """Level counts for the grid: given counts stay, unknown ones (None) get the largest common
    count L >= 2 with L^k * (product of the given ones) <= budget (at least 2)."""
    fixed = 1
    for c in n_levels:
        if c is not None:
            fixed *= c
    free = sum(c is None for c in n_levels)
    if not free:
        return list(n_levels)
    L = 2
    while budget is not None and fixed * (L + 1) ** free <= budget:
        L += 1
    return [L if c is None else c for c in n_levels]


def grid_indices(levels: list[int]) -> Iterator[tuple[int, ...]]:
    """Every combination of level indices, last dimension fastest."""
    return product(*[range(c) for c in levels])
