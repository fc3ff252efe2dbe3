"""Moved to ``refcla.golden.conformance.plugin`` (kept for one release).

``-p refcla.conformance.plugin`` still registers the suite's options and fixtures."""

import warnings

from refcla.golden.conformance.plugin import (  # noqa: F401 - re-exported for pytest
    adapter,
    pytest_addoption,
    pytest_configure,
    pytest_unconfigure,
)

warnings.warn(
    "refcla.conformance.plugin has moved to refcla.golden.conformance.plugin; the old path "
    "will be removed in the next release",
    DeprecationWarning,
    stacklevel=2,
)
