"""Moved to ``refcla.agent.ddpg`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.ddpg", "refcla.agent.ddpg")
