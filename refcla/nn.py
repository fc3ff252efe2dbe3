"""Moved to ``refcla.agent.nn`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.nn", "refcla.agent.nn")
