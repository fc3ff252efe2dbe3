"""Moved to ``refcla.agent.noise`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.noise", "refcla.agent.noise")
