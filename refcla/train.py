"""Moved to ``refcla.run.train`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.train", "refcla.run.train")
