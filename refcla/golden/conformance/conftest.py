"""Makes the suite work when collected by path: the plugin's hooks and fixture."""

from refcla.golden.conformance.plugin import (
    adapter,
    pytest_addoption,
    pytest_configure,
    pytest_unconfigure,
)

__all__ = ["adapter", "pytest_addoption", "pytest_configure", "pytest_unconfigure"]
