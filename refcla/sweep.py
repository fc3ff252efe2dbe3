"""Moved to ``refcla.run.sweep`` (this path is kept for one release)."""

from refcla._moved import forward

__getattr__ = forward("refcla.sweep", "refcla.run.sweep")

if __name__ == "__main__":  # pragma: no cover - python -m refcla.sweep
    import sys

    from refcla.run.sweep import main

    sys.exit(main())
