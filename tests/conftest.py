"""Shared test configuration: Hypothesis profiles selected by ``HYPOTHESIS_PROFILE``.

* ``dev`` (default): quick local runs.
* ``ci``: what ``.ci/run`` uses; at least 500 examples per property.
* ``thorough``: at least 10,000 examples per property, for nightly or release runs.

Set ``REFCLA_DERANDOMIZE=1`` for a fixed example database-free run.
"""

import os

# No rendering in tests: keeps dm_control from probing for a display (GLFW warning).
os.environ.setdefault("MUJOCO_GL", "disable")

from hypothesis import HealthCheck, settings

_common = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])
_derand = os.environ.get("REFCLA_DERANDOMIZE", "0") == "1"

settings.register_profile("dev", max_examples=50, derandomize=_derand, **_common)
settings.register_profile("ci", max_examples=500, derandomize=True, print_blob=True, **_common)
settings.register_profile("thorough", max_examples=10_000, derandomize=_derand, **_common)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
