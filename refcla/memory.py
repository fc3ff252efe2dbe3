"""Moved to ``refcla.replay.memory`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.memory", "refcla.replay.memory")
