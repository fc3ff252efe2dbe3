"""Moved to ``refcla.replay.lifetime`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.lifetime", "refcla.replay.lifetime")
