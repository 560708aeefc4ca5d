"""Which search trial owns each design: a table beside optuna's, in the same database.

Several ``explore search`` processes (on several machines) may share one optuna storage, each
writing its own results directory.  Before a design is evaluated, its trial claims it with an
INSERT on a primary key, which the database makes atomic: a design is evaluated by one
process only, and a process that proposes a design claimed elsewhere takes the owner's value
instead of computing it again.  A claim whose trial failed (its process was killed and its
trial failed on recovery, say) blocks nothing: the next trial that proposes the design takes it
over.
"""
from __future__ import annotations

from dataclasses import dataclass

import sqlalchemy as sa

from .storage import engine_for, racing

__all__ = ["Claims", "Claim"]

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


class Claims:
    """The claims of one study in the database at ``url``; ``open()`` connects and creates the
    table when it is missing (``close()`` disconnects)."""

    def __init__(self, url: str, study: str):
        self.url, self.study = url, study
        self.engine = None

    def open(self) -> "Claims":
        self.engine = engine_for(self.url)
        racing(lambda: _META.create_all(self.engine, checkfirst=True))
        return self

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

    def take_over(self, design: str, held: Claim, trial: int, owner: str) -> bool:
        """Move the claim ``held`` (whose trial failed) to ``trial`` of ``owner``; False when
        another process took it over first (one conditional UPDATE: atomic)."""
        key = ((_TABLE.c.study == self.study) & (_TABLE.c.design == design)
               & (_TABLE.c.trial == held.trial) & (_TABLE.c.owner == held.owner))
        with self.engine.begin() as conn:
            done = conn.execute(_TABLE.update().where(key).values(trial=trial, owner=owner))
        return done.rowcount == 1

    def close(self):
        if self.engine is not None:
            self.engine.dispose()
