"""Provenance: the library versions and the platform that produced a result.

Two machines with the same refcla, NumPy, Numba and MuJoCo can still give different bits:
NumPy's float64 ufuncs dispatch to CPU-specific SIMD code (AVX-512 or not) and its bundled
OpenBLAS picks a kernel family for the CPU, and both round some results apart in the last
bit (decision G4). Over thousands of training steps such a bit grows into another run.
A result is therefore reproducible bit for bit only where both its versions and its
platform fingerprint agree, and refcla records both:

* the golden files carry :func:`library_versions` in their header and
  ``refcla/golden/_shipped.py`` the :func:`platform_fingerprint` they were made on;
* every run folder carries ``provenance.json`` (:func:`run_provenance`, one record per
  start or resume of the run, decision VA9), so a committed result names the machine
  that made it.

Standard library and NumPy only; MuJoCo, Numba and dm_control are imported when asked.
"""

from __future__ import annotations

import ctypes
import glob
import os
import platform
import sys
from importlib import metadata

import numpy as np

__all__ = ["library_versions", "platform_fingerprint", "run_provenance"]


def library_versions() -> dict[str, str]:
    """Versions of refcla, NumPy, Numba and MuJoCo, recorded in every golden file."""
    import mujoco
    import numba

    from refcla import __version__

    return {
        "refcla": __version__,
        "numpy": np.__version__,
        "numba": numba.__version__,
        "mujoco": mujoco.__version__,
    }


def _blas_core() -> str:
    """The kernel family NumPy's bundled OpenBLAS chose for this CPU ("Haswell", ...)."""
    libs = os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs")
    for path in sorted(glob.glob(os.path.join(libs, "*openblas*"))):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_get_corename64_", "openblas_get_corename64_"):
            get = getattr(lib, name, None)
            if get is not None:
                get.restype = ctypes.c_char_p
                return get().decode()
    return "unknown"


def platform_fingerprint() -> str:
    """What, besides the library versions, sets the last bits of a result here.

    The machine, the CPU features NumPy detects (its SIMD code paths) and the kernel
    family its bundled OpenBLAS picked: the same versions give the same bytes on the same
    fingerprint, but two CPUs (AVX-512 or not, say) round some matrix products apart in
    the last bit. ``refcla golden generate`` records it in ``_shipped.py``; the
    regeneration test demands byte identity only where both versions and fingerprint
    agree (decision G4). The fingerprint is conservative: two fingerprints that differ
    may still give the same bytes for a given computation.
    """
    from numpy._core._multiarray_umath import __cpu_features__

    simd = " ".join(sorted(k for k, on in __cpu_features__.items() if on))
    return f"{platform.machine()}; NumPy CPU features: {simd}; OpenBLAS core: {_blas_core()}"


def _distribution_version(name: str) -> str | None:
    """The installed version of distribution ``name``, or None when it is not installed."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def run_provenance() -> dict:
    """What a run folder's ``provenance.json`` records of the process that trains it.

    ``versions``: :func:`library_versions` plus dm_control (the task models) and Python;
    ``platform``: :func:`platform_fingerprint`. Plain JSON values (decision VA9).
    """
    versions = library_versions()
    versions["dm_control"] = _distribution_version("dm-control")
    versions["python"] = platform.python_version()
    return {
        "versions": versions,
        "platform": platform_fingerprint(),
        "byteorder": sys.byteorder,
    }
