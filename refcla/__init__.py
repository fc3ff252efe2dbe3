"""refcla: a reference implementation of PER with the classification-and-swap scheme (CLA).

Shen & Tsai, "Memory Reduction through Experience Classification for Deep
Reinforcement Learning with Prioritized Experience Replay", IEEE SiPS 2019.

Importing ``refcla`` is cheap: sub-modules (and Numba) load only when used. It points
Numba's kernel cache at a per-user folder before any kernel exists
(``refcla._numba_cache``), so that nothing is written into the installed package.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]

from refcla import _numba_cache  # noqa: E402 - after __version__, which it does not need

_numba_cache.configure()
