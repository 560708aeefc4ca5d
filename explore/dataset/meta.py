"""Which spec a dataset belongs to: the identity recorded in its ``_study.json``.

A run on a results directory whose ``_study.json`` records another identity is refused with
the keys that differ (``explore.study.identity`` says what the identity is), so rows of two
different studies never mix in one dataset.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import cuspcore

from ..study.identity import identity_changes
from ..study.spec import StudySpec
from .store import ResultStore

__all__ = ["ResultsMismatch", "check_identity", "study_meta"]


class ResultsMismatch(ValueError):
    """The results directory holds geometries that this spec does not sample."""


def check_identity(store: ResultStore, current: dict, meta: dict, echo,
                   wanted: Callable[[], set] | None = None) -> dict:
    """Refuse a results directory written with another identity (``ResultsMismatch`` naming
    the keys that differ); record ``current`` (with ``meta``) in ``_study.json`` when it is
    new or n grew.  Without a ``_study.json`` but with rows, warn, and compare the stored ids
    with ``wanted()`` when given.  Returns the meta stored in the end."""
    stored = store.read_meta()
    if stored is not None and "identity" in stored:
        changes = identity_changes(stored["identity"], current)
        if changes:
            raise ResultsMismatch(f"{store.path}: holds rows of a study that differs from this "
                                  f"spec: {'; '.join(changes)} (use --results DIR, or restore "
                                  "the spec, or remove the directory)")
        old_n, new_n = stored["identity"].get("n", ""), current.get("n", "")
        if not (new_n.isdigit() and old_n.isdigit() and int(new_n) > int(old_n)):
            return stored
        meta = {**stored, **{k: v for k, v in meta.items() if k not in stored}}
    elif store.ids:
        echo(f"{store.path}/_study.json is missing: it is re-created from the current spec")
        foreign = len(store.ids - wanted()) if wanted is not None else 0
        if foreign:
            raise ResultsMismatch(f"{store.path}: holds {foreign} geometries that this spec "
                                  "does not sample (was the study changed?); use --results DIR "
                                  "or remove the directory")
    meta = {**meta, "identity": current, "cuspcore_version": cuspcore.__version__}
    store.write_meta(meta)
    return meta


def study_meta(spec: StudySpec) -> dict:
    """What _study.json records about a spec besides its identity (name, source, text)."""
    return {"name": spec.name, "source": spec.source, "spec": _spec_text(spec)}


def _spec_text(spec: StudySpec) -> str:
    try:
        return Path(spec.source).read_text() if spec.source and Path(spec.source).is_file() else ""
    except (OSError, UnicodeDecodeError):
        return ""
