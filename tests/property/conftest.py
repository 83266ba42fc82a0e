"""Hypothesis profiles for the property tests.

``ci`` (the default) is derandomized: the same examples on every run, no example database,
no deadline (the first flight compiles). ``fuzz`` draws fresh random examples, ten times as
many, for a longer hunt: ``HYPOTHESIS_PROFILE=fuzz pytest tests/property``.
"""

from __future__ import annotations

import os
import tempfile

from hypothesis import HealthCheck, settings
from hypothesis.configuration import set_hypothesis_home_dir

# Hypothesis's caches (no example database here) go outside the checkout
set_hypothesis_home_dir(
    os.path.join(
        tempfile.gettempdir(), f"slenderflight-hypothesis-{getattr(os, 'getuid', lambda: 0)()}"
    )
)

_COMMON = {
    "deadline": None,
    "database": None,
    "suppress_health_check": [
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.filter_too_much,
    ],
    "print_blob": True,
}
settings.register_profile("ci", derandomize=True, **_COMMON)
settings.register_profile("fuzz", derandomize=False, **_COMMON)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
settings.load_profile(PROFILE)

#: Examples per property under each profile: validation and the TOML round trip are cheap;
#: a flight (assembly, a short compiled flight) costs tens of milliseconds.
_EXAMPLES = {
    "ci": {"invalid": 2000, "round_trip": 2000, "fly": 200},
    "fuzz": {"invalid": 20000, "round_trip": 20000, "fly": 2000},
}


def examples(kind: str) -> int:
    """How many examples the property ``kind`` runs under the loaded profile."""
    return _EXAMPLES.get(PROFILE, _EXAMPLES["ci"])[kind]
