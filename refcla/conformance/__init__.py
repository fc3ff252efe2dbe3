"""Moved to ``refcla.golden.conformance`` (this path is kept for one release).

Run the suite with ``refcla conformance`` or
``pytest -p refcla.golden.conformance.plugin --pyargs refcla.golden.conformance``.
"""

from refcla._moved import forward

__getattr__ = forward("refcla.conformance", "refcla.golden.conformance")
