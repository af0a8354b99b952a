"""Shared pytest configuration: hypothesis profiles.

``fast`` (the default) keeps the suite short and is derandomized: every run draws the same
examples, so a CI run is reproducible, as the fuzz step's fixed seed makes it;
``thorough`` runs many more examples, new ones on every run, to explore. Pick one with the
environment variable ``SELFSENSE_HYPOTHESIS_PROFILE``::

    SELFSENSE_HYPOTHESIS_PROFILE=thorough python -m pytest tests -q
"""

from __future__ import annotations

import os
import warnings

from hypothesis import HealthCheck, settings

# deadline=None: timings on a shared CI machine are noisy, and the reference is slow by design.
settings.register_profile(
    "fast",
    max_examples=100,
    derandomize=True,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "thorough",
    max_examples=2000,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("SELFSENSE_HYPOTHESIS_PROFILE", "fast"))

# When a hypothesis test fails, its pytest plugin imports `hypothesis.extra._patching`
# (and libcst), which emits a DeprecationWarning at import; with `filterwarnings = error`
# that becomes an INTERNALERROR hiding the real failure. Import it once here, quietly.
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    try:
        import hypothesis.extra._patching  # noqa: F401
    except Exception:  # pragma: no cover - optional dependency of hypothesis
        pass
