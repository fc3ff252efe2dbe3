"""Moved to ``refcla.replay.cla`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.cla", "refcla.replay.cla")
