"""Families of designs as explore datasets: the segments between designs, each followed by
``cuspcore.family.family`` in a sandboxed child, one row per family (``explore families``, and
the certified events on a map's bracket edges)."""
