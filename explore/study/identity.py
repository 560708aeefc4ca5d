"""What makes stored results belong to a study: the spec's identity, kept in ``_study.json``.

The identity is every key that decides which designs a study samples (parameters, sampler,
seed, n, decimals, sigma, constraints), as exact text; the timeout, workers, backend and batch
size are not part of it (changing them never invalidates stored rows).  A run on a results
directory whose ``_study.json`` records another identity is refused with the keys that differ.
"""
from __future__ import annotations

from .design import exact_str
from .spec import FIELDS, StudySpec

__all__ = ["spec_identity", "identity_changes", "PREFIX_STABLE"]

PREFIX_STABLE = ("random", "sobol")     # a larger n keeps the first designs


def spec_identity(spec: StudySpec) -> dict[str, str]:
    """The keys that decide the designs of ``spec``, as flat ``key: exact text`` pairs."""
    out = {"name": spec.name, "sampler": spec.sampler, "seed": str(spec.seed),
           "n": "" if spec.n is None else str(spec.n), "decimals": str(spec.decimals),
           "sigma": "both" if len(spec.sigmas) == 2 else str(spec.sigmas[0])}
    for f in FIELDS:
        p = spec.params[f]
        key = f"params.{f}"
        if p.kind == "fixed":
            out[key] = exact_str(p.value)
        elif p.kind == "range":
            out[f"{key}.range"] = f"[{exact_str(p.range[0])}, {exact_str(p.range[1])}]"
            if p.steps is not None:
                out[f"{key}.steps"] = str(p.steps)
        else:
            out[f"{key}.values"] = "[" + ", ".join(exact_str(v) for v in p.values) + "]"
    c = spec.constraints
    out["constraints.platform_triangle"] = str(c.platform_triangle).lower()
    out["constraints.min_base_area"] = exact_str(c.min_base_area)
    out["constraints.min_platform_area"] = exact_str(c.min_platform_area)
    return out


def identity_changes(stored: dict[str, str], current: dict[str, str]) -> list[str]:
    """The differences that make stored rows foreign to the current spec, one readable line
    each ("key: X in the stored study, Y now").  A larger n is not one when the sampler's
    stream is prefix-stable (the stored designs are the first ones of the larger study)."""
    out = []
    for key in sorted(set(stored) | set(current)):
        old, new = stored.get(key, "(absent)"), current.get(key, "(absent)")
        if old == new:
            continue
        if (key == "n" and current.get("sampler") in PREFIX_STABLE
                and stored.get("sampler") == current.get("sampler")
                and old.isdigit() and new.isdigit() and int(new) > int(old)):
            continue
        out.append(f"{key}: {old} in the stored study, {new} now")
    return out
