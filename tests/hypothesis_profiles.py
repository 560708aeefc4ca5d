"""Hypothesis profiles of the property tests, registered when this module is imported.

* ``ci`` (the default): derandomized, no example database, no deadline, 6 examples of the
  expensive property test (each example analyses four robots; 40 in in its slow variant,
  ``SLOW_EXAMPLES``), no shrinking so that a failure is reported at once instead of spending
  minutes on shrinking (the failing geometry is printed).
* ``thorough`` (nightly): 300 random examples with shrinking, failures printed as a reproduction
  blob.

Choosing a profile: ``pytest --hypothesis-profile=thorough`` needs the profile registered
before pytest configures hypothesis, i.e. by a conftest or a plugin, not by a test module:
``python3 -m pytest -p tests.hypothesis_profiles --hypothesis-profile=thorough`` works as is,
and so does ``CUSPCORE_HYPOTHESIS_PROFILE=thorough pytest``.  When imported from a test module
with no profile chosen, the ``ci`` profile is loaded.
"""
from __future__ import annotations

import os

from hypothesis import HealthCheck, Phase, settings

CI_EXAMPLES = 6
SLOW_EXAMPLES = 40          # the slow variant of the expensive test (``scripts/test -m slow``)
THOROUGH_EXAMPLES = 300
PROFILES = ("ci", "thorough")
ENV = "CUSPCORE_HYPOTHESIS_PROFILE"

settings.register_profile(
    "ci", max_examples=CI_EXAMPLES, derandomize=True, database=None, deadline=None,
    phases=(Phase.explicit, Phase.generate), print_blob=False,
    suppress_health_check=[HealthCheck.too_slow])
settings.register_profile(
    "thorough", max_examples=THOROUGH_EXAMPLES, derandomize=False, database=None,
    deadline=None, print_blob=True, suppress_health_check=[HealthCheck.too_slow])


def select_profile() -> str:
    """Load $CUSPCORE_HYPOTHESIS_PROFILE, else keep a profile chosen on the command line, else
    load ``ci``; returns the active profile's name."""
    wanted = os.environ.get(ENV)
    if wanted:
        settings.load_profile(wanted)
    elif settings.get_current_profile_name() == "default":
        settings.load_profile("ci")
    return settings.get_current_profile_name()


ACTIVE = select_profile()
