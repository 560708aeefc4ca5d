"""explore: design-space studies of 3-RPR manipulators on top of ``cuspcore``.

    import explore
    report = explore.run_study("studies/quickstart.toml")   # results/quickstart/*.parquet
    df = explore.load("results/quickstart")                  # one row per geometry
    explore.top(df, 10); explore.intervals(df); explore.summary(df)
    explore.run_map("studies/map_record14.toml"); explore.load_regions("results/map_record14")
    explore.load_boundaries("results/map_record14")          # the traced curves' vertices

The shell interface is ``explore run | search | map | families | records | top | summary |
verify | report`` (``explore --help``).
"""
from .dataset.frames import format_summary, intervals, load, summary, top
from .dataset.meta import ResultsMismatch
from .dataset.rows import SCHEMA
from .engine.run import RunReport, run_study
from .map.boundaries import load_boundaries
from .family.store import load_families
from .family.run import run_families
from .map.regions import load_regions
from .map.run import run_map
from .study.design import Candidate, candidates, geometry_id
from .study.spec import StudySpec, StudySpecError, load_spec, parse_spec

__all__ = ["load", "intervals", "top", "summary", "format_summary", "run_study", "RunReport",
           "ResultsMismatch", "load_spec", "parse_spec", "StudySpec", "StudySpecError",
           "candidates", "Candidate", "geometry_id", "SCHEMA", "run_map", "load_boundaries",
           "load_regions", "run_families", "load_families"]
