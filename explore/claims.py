"""Which search trial owns each design: a table beside optuna's, in the same database.

Several ``explore search`` processes (on several machines) may share one optuna storage, each
writing its own results directory.  Before a design is evaluated, its trial claims it with an
INSERT on a primary key, which the database makes atomic: a design is evaluated by one
process only, and a process that proposes a design claimed elsewhere takes the owner's value
instead of computing it again.
"""
from __future__ import annotations

from dataclasses import dataclass

import sqlalchemy as sa

__all__ = ["Claims", "Claim", "engine_for"]

_META = sa.MetaData()
_TABLE = sa.Table(
    "explore_claims", _META,
    sa.Column("study", sa.String(512), primary_key=True),
    sa.Column("design", sa.String(64), primary_key=True),
    sa.Column("trial", sa.Integer, nullable=False),
    sa.Column("owner", sa.String(64), nullable=False))


@dataclass(frozen=True)
class Claim:
    """The trial (number) and owner (a results directory's id) that evaluate a design."""
    trial: int
    owner: str


def engine_for(url: str) -> sa.Engine:
    """An engine for ``url``; SQLite waits for the other writers' locks instead of failing."""
    kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    return sa.create_engine(url, **kwargs)


class Claims:
    """The claims of one study in the database at ``url``."""

    def __init__(self, url: str, study: str):
        self.engine, self.study = engine_for(url), study
        _META.create_all(self.engine, checkfirst=True)

    def claim(self, design: str, trial: int, owner: str) -> Claim:
        """Claim ``design`` for ``trial``; returns the claim that holds: this one, or the
        earlier one of another owner.  An earlier claim of the same owner (a trial of this
        results directory that was interrupted) passes to ``trial``."""
        row = {"study": self.study, "design": design, "trial": trial, "owner": owner}
        try:
            with self.engine.begin() as conn:
                conn.execute(_TABLE.insert().values(**row))
            return Claim(trial, owner)
        except sa.exc.IntegrityError:
            pass
        key = (_TABLE.c.study == self.study) & (_TABLE.c.design == design)
        with self.engine.begin() as conn:
            held = conn.execute(sa.select(_TABLE.c.trial, _TABLE.c.owner).where(key)).one()
            if held.owner != owner:
                return Claim(held.trial, held.owner)
            conn.execute(_TABLE.update().where(key).values(trial=trial))
        return Claim(trial, owner)

    def owned(self, owner: str) -> dict[str, int]:
        """design -> trial for the claims of ``owner``."""
        with self.engine.begin() as conn:
            rows = conn.execute(sa.select(_TABLE.c.design, _TABLE.c.trial).where(
                (_TABLE.c.study == self.study) & (_TABLE.c.owner == owner))).all()
        return {r.design: r.trial for r in rows}

    def close(self):
        self.engine.dispose()
