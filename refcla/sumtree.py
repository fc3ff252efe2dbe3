"""Moved to ``refcla.replay.sumtree`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.sumtree", "refcla.replay.sumtree")
