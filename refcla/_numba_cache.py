"""Where Numba keeps refcla's compiled kernels: a per-user cache, never the package.

Every kernel is ``@njit(cache=True)``. Left to itself, Numba writes the compiled code
next to the source, into ``site-packages/refcla/__pycache__``: files pip did not install
and does not remove, which then shadow a later editable install as a namespace package
(issue 12 §1), and which a read-only ``site-packages`` cannot take at all.
``refcla/__init__.py`` therefore calls :func:`configure` before any kernel module is
imported. It points ``NUMBA_CACHE_DIR`` at

1. ``$NUMBA_CACHE_DIR`` itself when the user set it (non-empty): left alone;
2. else ``$XDG_CACHE_HOME/refcla/numba`` (an absolute ``XDG_CACHE_HOME``), or
   ``~/.cache/refcla/numba``, when that folder can be created and written;
3. else ``<temp dir>/refcla-numba-<uid>``, created with mode 0700 and used only when it
   is a real folder owned by this user that no one else can write (Numba's cache files
   are loaded as code); failing that, a fresh private temporary folder for this process.

Numba reads ``NUMBA_CACHE_DIR`` when it is first imported, and chooses a kernel's cache
folder when the kernel is decorated, i.e. when its refcla module is imported. When Numba
was imported before refcla, :func:`configure` also sets ``numba.config.CACHE_DIR``, which
is what the decorator reads. Numba keys the cache by the source file's folder and
content, so a regular and an editable install of refcla never share entries.

This module uses only ``os`` and ``sys`` (``tempfile`` only on the fallback path), so
``refcla --help`` stays light.
"""

from __future__ import annotations

import os
import sys

__all__ = ["ENV", "configure", "default_cache_dir"]

#: The environment variable Numba reads.
ENV = "NUMBA_CACHE_DIR"


def _usable(path: str) -> bool:
    """Create ``path`` if needed; True when this process can write into it."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def _private(path: str) -> bool:
    """True when ``path`` is a real folder of this user that nobody else can write."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    import stat

    own = not hasattr(os, "getuid") or st.st_uid == os.getuid()
    return stat.S_ISDIR(st.st_mode) and own and not st.st_mode & 0o022


def default_cache_dir() -> str:
    """The per-user folder for refcla's compiled kernels (created if needed).

    ``$XDG_CACHE_HOME/refcla/numba`` or ``~/.cache/refcla/numba``; when that cannot be
    written, a private folder in the temporary directory (see the module docstring).
    """
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = xdg if os.path.isabs(xdg) else os.path.join(os.path.expanduser("~"), ".cache")
    path = os.path.join(base, "refcla", "numba")
    if _usable(path):
        return path
    import tempfile

    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    shared = os.path.join(tempfile.gettempdir(), f"refcla-numba-{user}")
    try:
        os.mkdir(shared, 0o700)
    except OSError:
        pass  # exists already (checked next), or the temp dir is not writable
    if _private(shared) and os.access(shared, os.W_OK | os.X_OK):
        return shared
    return tempfile.mkdtemp(prefix="refcla-numba-")


def configure() -> str:
    """Point Numba's cache at :func:`default_cache_dir` unless the user chose a folder.

    Sets ``os.environ["NUMBA_CACHE_DIR"]`` (inherited by sweep workers and other child
    processes) and, when Numba is already imported, ``numba.config.CACHE_DIR``.
    Returns the folder in use ("" when no folder could be written: Numba's defaults).
    """
    chosen = os.environ.get(ENV, "")
    if chosen:
        return chosen
    numba = sys.modules.get("numba")
    config = getattr(numba, "config", None)
    if config is not None and getattr(config, "CACHE_DIR", ""):
        return config.CACHE_DIR  # set in numba.config directly: the user's choice
    try:
        path = default_cache_dir()
    except OSError:  # no writable folder anywhere: leave Numba to its own defaults
        return ""
    os.environ[ENV] = path
    if config is not None:
        config.CACHE_DIR = path
        # Numba re-reads its settings from the environment when a NUMBA_ variable
        # changed since it last looked; record ours as seen, so that this does not
        # reset other settings the user made in numba.config directly.
        seen = getattr(getattr(config, "_env_reloader", None), "old_environ", None)
        if isinstance(seen, dict):
            seen[ENV] = path
    return path
