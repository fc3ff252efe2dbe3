"""Moved to ``refcla.replay.schemes`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.schemes", "refcla.replay.schemes")
