"""refcla: a reference implementation of PER with the classification-and-swap scheme (CLA).

Shen & Tsai, "Memory Reduction through Experience Classification for Deep
Reinforcement Learning with Prioritized Experience Replay", IEEE SiPS 2019.

Importing ``refcla`` is cheap: sub-modules (and Numba) load only when used.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
