"""Checks of a result by other routes: Krawczyk proofs of a slice's cusps without msolve
(``proof``), the independent invariants of ``cuspcore verify`` (``verify``), and the structural
facts of the paper (``facts``: P_sing, Q, modulo primes)."""
