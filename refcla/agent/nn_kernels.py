"""The Numba kernels of the agent layer, and the array checks its modules share.

The element-wise work of :mod:`refcla.agent.mlp` and :mod:`refcla.agent.optim` (bias plus
ReLU, ReLU backward fused with the bias gradient, optimiser steps, soft update, finiteness
check) runs here, plain Python under ``@njit``, each also usable uncompiled through
``.py_func`` (GUIDE §3, one source, two speeds). The formulas are in the docstrings of
:class:`~refcla.agent.optim.Adamax`, :class:`~refcla.agent.optim.Adam` and
:mod:`refcla.agent.nn`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from refcla.checks import check_dtype

__all__ = [
    "DTYPES",
    "FINITE_MAX",
    "all_finite",
    "as_dtype",
    "check_flat",
    "nn_adam_step",
    "nn_adamax_step",
    "nn_all_finite",
    "nn_bias_relu",
    "nn_outer_relu_backward",
    "nn_relu_backward",
    "nn_side_bias_relu",
    "nn_soft_update",
]

#: The dtypes of networks and optimisers (float64 by default, float32 as an option).
DTYPES = (np.dtype(np.float64), np.dtype(np.float32))
#: The largest finite value of each dtype, the bound :func:`nn_all_finite` compares with.
FINITE_MAX = {dt: dt.type(np.finfo(dt).max) for dt in DTYPES}

# --------------------------------------------------------------------------------------------
# Kernels. Plain Python under @njit; each runs uncompiled through ``.py_func``. They assume
# valid input (shapes, dtypes and contiguity are checked by the callers). Scalars are passed
# in the arrays' dtype so that a float32 network computes in float32 throughout.
# ``error_model="numpy"`` lets LLVM vectorise divisions (no Python ZeroDivisionError checks);
# every division below has a strictly positive denominator.
# --------------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def nn_bias_relu(z, b):  # pragma: no cover - compiled; tested through py_func
    """In place: ``z[i, j] = relu(z[i, j] + b[j])``, with ``relu(v) = 0 if v < 0 else v`` (NaN
    propagates)."""
    zero = z.dtype.type(0)  # a literal 0 would unify float32 with int to float64
    n, m = z.shape
    for i in range(n):
        for j in range(m):
            v = z[i, j] + b[j]
            z[i, j] = zero if v < zero else v
    return z


@njit(cache=True, error_model="numpy")
def nn_side_bias_relu(base, side, ws, b, out):  # pragma: no cover
    """``out[i, j] = relu(base[i, j] + sum_k side[i, k] * ws[k, j] + b[j])``.

    The side terms are added to ``base`` in increasing ``k``, then the bias. ``out`` may be
    ``base`` (in place).
    """
    zero = out.dtype.type(0)
    n, m = out.shape
    d = side.shape[1]
    for i in range(n):
        for j in range(m):
            out[i, j] = base[i, j]
        for k in range(d):
            s = side[i, k]
            for j in range(m):
                out[i, j] += s * ws[k, j]
        for j in range(m):
            v = out[i, j] + b[j]
            out[i, j] = zero if v < zero else v
    return out


@njit(cache=True, error_model="numpy")
def nn_relu_backward(g, h, db, with_bias):  # pragma: no cover
    """In place ``g[i, j] = g[i, j] if h[i, j] > 0 else 0`` (``h`` is the ReLU output), and,
    if ``with_bias``, ``db[j] = sum_i g[i, j]`` over rows in increasing order."""
    zero = g.dtype.type(0)
    n, m = g.shape
    if with_bias:
        for j in range(m):
            db[j] = zero
    for i in range(n):
        for j in range(m):
            v = g[i, j] if h[i, j] > zero else zero
            g[i, j] = v
            if with_bias:
                db[j] += v
    return g


@njit(cache=True, error_model="numpy")
def nn_outer_relu_backward(gcol, wrow, h, out, db, with_bias):  # pragma: no cover
    """Backward through a width-1 layer into a ReLU layer, fused:
    ``out[i, j] = gcol[i] * wrow[j] if h[i, j] > 0 else 0`` (the product ``g W^T`` of an
    ``(n, 1)`` delta with a ``(1, m)`` weight row, masked by ReLU'), and, if ``with_bias``,
    ``db[j] = sum_i out[i, j]``."""
    zero = out.dtype.type(0)
    n, m = out.shape
    if with_bias:
        for j in range(m):
            db[j] = zero
    for i in range(n):
        c = gcol[i]
        for j in range(m):
            v = c * wrow[j] if h[i, j] > zero else zero
            out[i, j] = v
            if with_bias:
                db[j] += v
    return out


@njit(cache=True, error_model="numpy")
def nn_adamax_step(
    theta,
    grad,
    m,
    u,
    lr_t,
    beta1,
    one_minus_beta1,
    beta2,
    eps,
    weight_decay,
    decay_mask,
    average,
    tau,
    one_minus_tau,
    with_average,
    tiny,
):  # pragma: no cover
    """One Adamax step in place on flat arrays (see :class:`Adamax` for the formulas).

    ``lr_t`` is the bias-corrected step size ``lr / (1 - beta1**t)``. When
    ``weight_decay != 0`` the gradient is ``grad + weight_decay * decay_mask * theta``. When
    ``with_average``, also ``average[i] = tau * theta_new[i] + one_minus_tau * average[i]``
    (:func:`soft_update` fused into the same pass). Moments below ``tiny`` (the smallest
    normal number of the dtype) in magnitude are set to 0 (NaN is kept).
    """
    zero = theta.dtype.type(0)
    for i in range(theta.size):
        g = grad[i]
        if weight_decay != zero:
            g = g + weight_decay * decay_mask[i] * theta[i]
        mi = beta1 * m[i] + one_minus_beta1 * g
        mi = zero if abs(mi) < tiny else mi
        a = abs(g)
        c = beta2 * u[i]
        ui = a if a > c else c
        ui = zero if ui < tiny else ui
        m[i] = mi
        u[i] = ui
        th = theta[i] - lr_t * mi / (ui + eps)
        theta[i] = th
        if with_average:
            average[i] = tau * th + one_minus_tau * average[i]
    return theta


@njit(cache=True, error_model="numpy")
def nn_adam_step(
    theta,
    grad,
    m,
    v,
    step_size,
    beta1,
    one_minus_beta1,
    beta2,
    one_minus_beta2,
    eps,
    sqrt_bias2,
    weight_decay,
    decay_mask,
    average,
    tau,
    one_minus_tau,
    with_average,
    tiny,
):  # pragma: no cover
    """One Adam step in place on flat arrays (see :class:`Adam` for the formulas).

    ``step_size = lr / (1 - beta1**t)`` and ``sqrt_bias2 = sqrt(1 - beta2**t)``, so that
    ``theta -= step_size * m / (sqrt(v) / sqrt_bias2 + eps)``. Weight decay, the fused
    average and the flush of subnormal moments as in :func:`nn_adamax_step`.
    """
    zero = theta.dtype.type(0)
    for i in range(theta.size):
        g = grad[i]
        if weight_decay != zero:
            g = g + weight_decay * decay_mask[i] * theta[i]
        mi = beta1 * m[i] + one_minus_beta1 * g
        mi = zero if abs(mi) < tiny else mi
        vi = beta2 * v[i] + one_minus_beta2 * (g * g)
        vi = zero if vi < tiny else vi
        m[i] = mi
        v[i] = vi
        th = theta[i] - step_size * mi / (np.sqrt(vi) / sqrt_bias2 + eps)
        theta[i] = th
        if with_average:
            average[i] = tau * th + one_minus_tau * average[i]
    return theta


@njit(cache=True, error_model="numpy")
def nn_soft_update(target, source, tau, one_minus_tau):  # pragma: no cover
    """In place: ``target[i] = tau * source[i] + one_minus_tau * target[i]``."""
    for i in range(target.size):
        target[i] = tau * source[i] + one_minus_tau * target[i]
    return target


@njit(cache=True, error_model="numpy")
def nn_all_finite(x, big):  # pragma: no cover
    """True if every element of the flat array ``x`` is finite: ``|x[i]| <= big`` with ``big``
    the largest finite value of the dtype (false for NaN and for infinities)."""
    ok = True
    for i in range(x.size):
        ok = ok & (abs(x[i]) <= big)
    return ok


# --------------------------------------------------------------------------------------------
# Array checks shared by the MLP, the optimisers and DDPG (the edge of the agent layer)
# --------------------------------------------------------------------------------------------


def as_dtype(dtype: object, name: str = "dtype") -> np.dtype:
    """``dtype`` as ``numpy.dtype`` float64 or float32 (:func:`refcla.checks.check_dtype`)."""
    return np.dtype(check_dtype(dtype, name))


def check_flat(x: object, name: str, size: int, dtype: np.dtype) -> np.ndarray:
    """``x`` if it is a C-contiguous ``(size,)`` array of ``dtype``, else a clear error."""
    if not isinstance(x, np.ndarray):
        raise TypeError(f"{name} must be a numpy array, got {type(x).__name__}")
    if x.dtype != dtype:
        raise TypeError(f"{name} must have dtype {dtype}, got {x.dtype}")
    if x.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {x.shape}")
    if not x.flags.c_contiguous:
        raise ValueError(f"{name} must be C-contiguous")
    return x


def all_finite(x: np.ndarray) -> bool:
    """Return True if every element of the float array ``x`` is finite (one fused pass)."""
    if not isinstance(x, np.ndarray) or x.dtype not in DTYPES:
        raise TypeError("x must be a float64 or float32 numpy array")
    return bool(nn_all_finite(np.ascontiguousarray(x).reshape(-1), FINITE_MAX[x.dtype]))
