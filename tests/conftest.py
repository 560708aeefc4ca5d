"""Test configuration.  Slow cases are marked ``slow`` and deselected by default (pyproject's
addopts); run them with ``scripts/test -m slow``, or everything with ``scripts/test -m ''``."""
import hypothesis_profiles  # noqa: F401  (registers the ci / thorough profiles before hypothesis loads one)
