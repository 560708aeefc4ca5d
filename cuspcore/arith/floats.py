"""Polynomials evaluated in floats, and Newton's method: steering and display only.

Nothing computed here decides a count, a sign or an inclusion: these floats choose where the
certified steps look (a box's centre, a step length, a candidate event) and draw pictures.

``FloatPolynomials`` evaluates flint polynomials (of any context) at one point with their
Jacobian, at many points at once, or at points of any shape (values only); some variables may be
fixed to a float (the display substitutes b = b3y).  ``newton`` is the one Newton (or chord)
iteration of the continuations, with a stopping rule that knows the noise floor of these large
polynomials.
"""
from __future__ import annotations

import numpy as np

__all__ = ["FloatPolynomials", "newton"]


class FloatPolynomials:
    """Polynomials evaluated in floats with their Jacobians.  ``fixed``: {variable name: value}
    substituted first; a point gives the remaining variables in the context's order."""

    def __init__(self, polys, fixed: dict[str, float] | None = None):
        fixed = dict(fixed or {})
        polys = list(polys)
        names = tuple(polys[0].context().names()) if polys else ()
        keep = [i for i, n in enumerate(names) if n not in fixed]
        subst = [(i, float(fixed[n])) for i, n in enumerate(names) if n in fixed]
        terms: dict[tuple[int, tuple], list] = {}
        for n, p in enumerate(polys):
            for e, cf in zip(p.monoms(), p.coeffs()):
                e = [int(v) for v in e]
                value = float(cf)
                long = np.longdouble(int(cf.p)) / np.longdouble(int(cf.q))
                for i, x in subst:
                    value *= x ** e[i]
                    long *= np.longdouble(x) ** e[i]
                key = (n, tuple(e[i] for i in keep))
                acc = terms.setdefault(key, [0.0, np.longdouble(0)])
                acc[0] += value
                acc[1] += long
        items = sorted(terms.items())          # by polynomial: contiguous runs per owner
        self.n, self.nvars = len(polys), len(keep)
        self.names = tuple(names[i] for i in keep)
        self.owner = np.array([k[0] for k, _ in items], dtype=np.int64)
        self.exps = np.array([k[1] for k, _ in items], dtype=np.int64).reshape(-1, self.nvars)
        self.exps_t = np.ascontiguousarray(self.exps.T, dtype=float)   # (nvars, terms)
        self.coeffs = np.array([v[0] for _, v in items])
        # long double residuals (x87: 64-bit mantissa where the platform has it): the values
        # of these large polynomials cancel a lot, and Newton stalls at their noise floor
        self.coeffs_long = np.array([v[1] for _, v in items], dtype=np.longdouble)
        self.top = int(self.exps.max()) if len(items) else 0
        self.starts = np.searchsorted(self.owner, np.arange(self.n))
        if len(set(self.starts.tolist())) != self.n:
            self.starts = None      # a zero polynomial: ``batch`` falls back to ``__call__``
        # the monomials as products of a few table lookups: variables in groups whose table
        # of power products (at most ~ as large as the number of terms) is built per point
        T = self.top + 1
        size = max(T, min(4096, len(self.coeffs)))
        per = max(1, int(np.log(size) / np.log(T))) if T > 1 else max(1, self.nvars)
        self.groups = [list(range(g, min(self.nvars, g + per)))
                       for g in range(0, self.nvars, per)]
        self.group_index = []
        for grp in self.groups:
            idx = np.zeros(len(self.coeffs), dtype=np.int64)
            for v in grp:
                idx = idx * T + self.exps[:, v]
            self.group_index.append(idx)

    def _monomials(self, pw, coeffs):
        """coeffs times the monomials at the point whose powers are ``pw`` (nvars, top + 1)."""
        mono = coeffs.copy()
        for grp, idx in zip(self.groups, self.group_index):
            table = pw[grp[0]]
            for v in grp[1:]:
                table = np.multiply.outer(table, pw[v]).ravel()
            mono *= table[idx]
        return mono

    def values(self, z) -> np.ndarray:
        """The values (n,) at z, without the Jacobian, computed in long double (returned as
        floats)."""
        z = np.asarray(z, dtype=np.longdouble)
        pw = z[:, None] ** np.arange(self.top + 1)[None, :]
        with np.errstate(over="ignore", invalid="ignore"):   # a diverging corrector: inf/nan
            mono = self._monomials(pw, self.coeffs_long)
            if self.starts is not None:                     # contiguous runs per polynomial
                return np.add.reduceat(mono, self.starts).astype(float)
            out = np.zeros(self.n, dtype=np.longdouble)
            np.add.at(out, self.owner, mono)
            return out.astype(float)

    def evaluate(self, X) -> np.ndarray:
        """Values at the points X (shape (..., nvars)): shape (..., n)."""
        X = np.asarray(X, dtype=float)
        powers = X[..., None] ** np.arange(self.top + 1)
        mono = np.broadcast_to(self.coeffs, X.shape[:-1] + self.coeffs.shape).copy()
        for v in range(self.nvars):
            mono = mono * powers[..., v, :][..., self.exps[:, v]]
        out = np.zeros(X.shape[:-1] + (self.n,))
        for k in range(self.n):
            out[..., k] = mono[..., self.owner == k].sum(axis=-1)
        return out

    def batch(self, Z) -> tuple[np.ndarray, np.ndarray]:
        """(values (P, n), Jacobians (P, n, nvars)) at the P points of Z."""
        Z = np.asarray(Z, dtype=float)
        if self.starts is None:
            out = [self(z) for z in Z]
            return np.array([v for v, _ in out]), np.array([j for _, j in out])
        P, nv = Z.shape
        pw = Z[:, :, None] ** np.arange(self.top + 1)[None, None, :]
        cols = [pw[:, v, :][:, self.exps[:, v]] for v in range(nv)]
        pre = [np.ones((P, len(self.coeffs)))]
        for v in range(nv):
            pre.append(pre[-1] * cols[v])
        suf = [np.ones((P, len(self.coeffs)))]
        for v in reversed(range(nv)):
            suf.append(suf[-1] * cols[v])
        suf = suf[::-1]
        val = np.add.reduceat(self.coeffs * pre[nv], self.starts, axis=1)
        jac = np.empty((P, self.n, nv))
        for v in range(nv):
            e = self.exps[:, v]
            d = pw[:, v, :][:, np.maximum(e - 1, 0)] * np.where(e > 0, e, 0)
            jac[:, :, v] = np.add.reduceat(self.coeffs * pre[v] * suf[v + 1] * d, self.starts,
                                           axis=1)
        return val, jac

    def __call__(self, z) -> tuple[np.ndarray, np.ndarray]:
        """(values (n,), Jacobian (n, nvars)) at the point z."""
        z = np.asarray(z, dtype=float)
        if self.starts is None:
            return self._call_products(z)
        nv = len(z)
        pw = z[:, None] ** np.arange(self.top + 1)[None, :]
        mono = self._monomials(pw, self.coeffs)
        val = np.add.reduceat(mono, self.starts)
        # d/dz_v of c z^a is a_v (c z^a) / z_v: one product per variable, all in one pass
        # (not where z_v^a_v could underflow)
        jac = np.add.reduceat(self.exps_t * mono, self.starts, axis=1).T
        for v in range(nv):
            if abs(z[v]) > 1e-100:
                jac[:, v] /= z[v]
            else:
                rest = self.coeffs * self.exps[:, v]
                for w in range(nv):
                    rest = rest * (pw[w, self.exps[:, w]] if w != v
                                   else pw[v, np.maximum(self.exps[:, v] - 1, 0)])
                jac[:, v] = np.add.reduceat(rest, self.starts)
        return val, jac

    def _call_products(self, z) -> tuple[np.ndarray, np.ndarray]:
        """``__call__`` by prefix and suffix products (any z, a zero polynomial allowed)."""
        nv = len(z)
        pw = z[:, None] ** np.arange(self.top + 1)[None, :]
        cols = [pw[v, self.exps[:, v]] for v in range(nv)]
        pre = [np.ones(len(self.coeffs))]
        for v in range(nv):
            pre.append(pre[-1] * cols[v])
        suf = [np.ones(len(self.coeffs))]
        for v in reversed(range(nv)):
            suf.append(suf[-1] * cols[v])
        suf = suf[::-1]   # suf[v] = prod_{w >= v}
        val = np.bincount(self.owner, self.coeffs * pre[nv], minlength=self.n)
        jac = np.empty((self.n, nv))
        for v in range(nv):
            e = self.exps[:, v]
            d = np.where(e > 0, pw[v, np.maximum(e - 1, 0)], 0.0) * e
            jac[:, v] = np.bincount(self.owner, self.coeffs * pre[v] * suf[v + 1] * d,
                                    minlength=self.n)
        return val, jac


def _converged(dz, z, prev, it, tol) -> bool:
    """|dz| below tol (relative), or stalled at the float noise floor (the residuals of these
    large polynomials are ~1e-16 of their terms' sum): |dz| < 1e-7 and not halving."""
    step = float(np.max(np.abs(dz) / (1 + np.abs(z))))
    return step < tol or (it >= 3 and step < 1e-7 and prev is not None and step > 0.5 * prev)


def newton(fun, z, *, matrix=None, residual=None, iters: int = 8, tol: float = 1e-9):
    """Newton's method on F(z) = 0 from z: ``fun(z)`` returns (F, F'(z)); with ``matrix`` the
    chord method (that fixed matrix, and ``residual(z)`` for F alone).  Returns (z, iterations)
    or None (a singular matrix, a diverging iterate, or no convergence)."""
    z = np.array(z, dtype=float)
    prev = None
    for it in range(1, iters + 1):
        if matrix is None:
            f, M = fun(z)
        else:
            f, M = residual(z), matrix
        try:
            dz = np.linalg.solve(M, f)
        except np.linalg.LinAlgError:
            return None
        z = z - dz
        if not np.all(np.isfinite(z)):
            return None
        if _converged(dz, z, prev, it, tol):
            return z, it
        prev = float(np.max(np.abs(dz) / (1 + np.abs(z))))
    return None
