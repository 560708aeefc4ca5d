"""optuna's storage behind one adapter: opening a search's optuna study on an RDB storage, and
the few calls of optuna's private storage API a search needs.

optuna keeps trial attributes written from inside a sampler, a trial looked up by number, and
the parameters of an enqueued trial behind ``study._storage`` and its system attributes; they
are used here only, so that an optuna release that moves them breaks one module, and
``tests/explore/test_search_recovery.py`` exercises each of them on the installed optuna.  Tested range:
``TESTED`` (pyproject pins the same).
"""
from __future__ import annotations

import time
from pathlib import Path

import optuna
import sqlalchemy as sa
from optuna.trial import FrozenTrial

__all__ = ["TESTED", "engine_for", "open_study", "check_storage", "sqlite_url", "set_system_attr",
           "set_user_attr", "trial_by_number", "enqueued_params", "identity_of", "record_identity",
           "racing"]

TESTED = ((4, 2), (6, 0))       # optuna >= 4.2, < 6


def _version() -> tuple[int, int]:
    major, minor = optuna.__version__.split(".")[:2]
    return int(major), int(minor)


def engine_for(url: str) -> sa.Engine:
    """An SQLAlchemy engine for ``url``; SQLite waits for the other writers' locks (60 s)
    instead of failing."""
    kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    return sa.create_engine(url, **kwargs)


def racing(make, attempts: int = 10):
    """``make()``, retried while another process is creating the same database schema (two
    searches started together on a new storage race to create its tables)."""
    for i in range(attempts):
        try:
            return make()
        except sa.exc.DBAPIError:
            if i == attempts - 1:
                raise
            time.sleep(0.5 + i)


def open_study(name: str, url: str, sampler: optuna.samplers.BaseSampler) -> optuna.Study:
    """The optuna study ``name`` on the RDB storage ``url`` (created when new), maximizing."""
    lo, hi = TESTED
    if not lo <= _version() < hi:
        raise RuntimeError(f"optuna {optuna.__version__} is outside the tested range "
                           f"{lo[0]}.{lo[1]} to {hi[0]}.{hi[1]} (exclusive): "
                           "pip install 'optuna>=4.2,<6'")
    kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    return racing(lambda: optuna.create_study(
        study_name=name, storage=optuna.storages.RDBStorage(url, engine_kwargs=kwargs),
        direction="maximize", load_if_exists=True, sampler=sampler))


def sqlite_url(path) -> str:
    """The SQLAlchemy URL of the SQLite file ``path``, escaped (a directory named ``a?b`` or
    ``%41`` stays that directory)."""
    return sa.engine.URL.create("sqlite", database=str(path)).render_as_string()


def _sqlite_problem(url: sa.engine.URL) -> str | None:
    db = url.database
    if not db or db == ":memory:" or db.startswith("file::memory:"):
        return "an in-memory SQLite database (its trials would vanish at exit): give a file, " \
               "sqlite:///PATH"
    path = Path(db)
    if path.exists():
        if not path.is_file():
            return f"{db} is not a regular file"
        with open(path, "rb") as fh:
            head = fh.read(16)
        if head and head != b"SQLite format 3\x00":
            return f"{db} is not an SQLite database"
    elif not path.parent.is_dir():
        return f"no such directory {str(path.parent)!r}"
    return None


def check_storage(url: str) -> str | None:
    """Why the storage URL cannot hold a search (one line), or None.  An SQLite URL must name
    a file that is a database or can become one; any URL must connect."""
    try:
        parsed = sa.engine.make_url(url)
    except sa.exc.ArgumentError as exc:
        return str(exc).splitlines()[0]
    if parsed.get_backend_name() == "sqlite":
        problem = _sqlite_problem(parsed)
        if problem is not None:
            return problem
    try:
        with engine_for(url).connect():
            pass
    except Exception as exc:   # noqa: BLE001 - SQLAlchemy raises many kinds
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return None


def _id(trial) -> int:
    return trial._trial_id


def set_system_attr(study: optuna.Study, trial, key: str, value) -> None:
    """A system attribute of a trial still running (what a sampler records of its state)."""
    study._storage.set_trial_system_attr(_id(trial), key, value)


def set_user_attr(study: optuna.Study, trial, key: str, value) -> None:
    """A user attribute of any trial of ``study``, also one asked by another process."""
    study._storage.set_trial_user_attr(_id(trial), key, value)


def trial_by_number(study: optuna.Study, number: int) -> FrozenTrial:
    """The trial ``number`` of ``study``, as stored now."""
    storage = study._storage
    return storage.get_trial(storage.get_trial_id_from_study_id_trial_number(study._study_id,
                                                                             number))


def identity_of(study: optuna.Study) -> dict | None:
    """The search identity recorded on the optuna study (None: a study that predates it)."""
    return study.user_attrs.get("explore:identity")


def record_identity(study: optuna.Study, identity: dict) -> None:
    study.set_user_attr("explore:identity", identity)


def enqueued_params(trial: FrozenTrial) -> dict | None:
    """The parameters a trial was enqueued with (``Study.enqueue_trial``), whatever the sampler
    had written when it was interrupted; None for a trial that was not enqueued."""
    fixed = trial.system_attrs.get("fixed_params")
    return dict(fixed) if fixed is not None else None
