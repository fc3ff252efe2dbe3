r"""Multilayer perceptrons with hand-written backpropagation, and the Adamax and Adam optimisers.

This module knows nothing about reinforcement learning: it provides the building blocks
that :mod:`refcla.agent.ddpg` assembles into an actor and a critic.

Forward pass
------------
An MLP with layers :math:`l = 0, \dots, L-1` maps a batch :math:`X \in \mathbb{R}^{n \times d_0}`
(one row per example) through

.. math::

    z_l = [h_{l-1},\ s]\, W_l + b_l, \qquad h_l = \sigma_l(z_l), \qquad h_{-1} = X,

where :math:`\sigma_l` is ``relu`` (:math:`\max(z, 0)`), ``tanh`` or ``identity``, and
:math:`s \in \mathbb{R}^{n \times d_s}` is an optional *side input* that is concatenated to
the input of one chosen layer (``side_layer``). The critic of DDPG uses it to let the action
enter at the second layer (Lillicrap et al. 2016). The concatenation is never formed: the
rows of :math:`W_l` split into a main block :math:`W_l^h` (the first rows) and a side block
:math:`W_l^s` (the last :math:`d_s` rows), and :math:`z_l = h_{l-1} W_l^h + s\, W_l^s + b_l`.

Backward pass
-------------
Given :math:`G = \partial \ell / \partial h_{L-1}` for a scalar loss :math:`\ell`, each layer
from the top down turns the gradient with respect to its output into

.. math::

    \partial \ell / \partial z_l = \partial \ell / \partial h_l \odot \sigma_l'(z_l), \qquad
    \partial \ell / \partial W_l = [h_{l-1}, s]^\top\, \partial \ell / \partial z_l, \qquad
    \partial \ell / \partial b_l = \mathbf{1}^\top \partial \ell / \partial z_l,

    \partial \ell / \partial h_{l-1} = \partial \ell / \partial z_l\, (W_l^h)^\top, \qquad
    \partial \ell / \partial s = \partial \ell / \partial z_l\, (W_l^s)^\top,

with :math:`\mathrm{relu}'(z) = [z > 0]` (0 at :math:`z = 0`), :math:`\tanh'(z) = 1 - \tanh^2 z`.
:meth:`MLP.backward` computes only what is asked for: without parameter gradients and input
gradient it stops at the side layer, so :math:`\partial Q / \partial a` of a critic costs two
small products and no weight gradient.

Storage
-------
All parameters of one network live in one flat, contiguous vector (``MLP.params``); layer
:math:`l` occupies ``W_l`` (shape ``(fan_in_l, width_l)``, C order, main rows first, side rows
last) followed by ``b_l``, in layer order (``MLP.layout()``). Gradients use the same layout, so
an optimiser step and a soft target update are one pass over one array each. Forward
activations and backward deltas live in a :class:`Tape`, preallocated for a batch capacity and
reused, so the hot path allocates nothing. Every buffer has the network's dtype (float64 by
default, float32 as an option) and nothing is silently upcast.

Initialisation
--------------
As in DDPG (Lillicrap et al. 2016, Sec. 7): the weights and biases of the hidden layers are
drawn from :math:`U(-1/\sqrt{f}, 1/\sqrt{f})` with :math:`f` the fan-in of the layer (side rows
included), and those of the final layer from :math:`U(-3\cdot10^{-3}, 3\cdot10^{-3})`. Both are
configurable. Draws are made layer by layer, ``W`` then ``b``, in float64 with
``rng.uniform`` and then cast to the network's dtype.

Optimisers
----------
:class:`Adamax` (Kingma & Ba 2015, Alg. 2; the optimiser of the paper) and :class:`Adam`
(Kingma & Ba 2015, Alg. 1) work on a flat parameter vector; their formulas are in their
docstrings. An optional L2 weight decay :math:`\lambda` adds :math:`\lambda\,\theta` to the
gradient of the coordinates selected by a mask (the weights, not the biases), which is the
gradient of :math:`\tfrac{\lambda}{2}\lVert W \rVert^2` added to the loss (coupled L2, as in
DDPG; not decoupled AdamW decay).

:func:`soft_update` is Polyak averaging, :math:`\theta' \leftarrow \tau\theta + (1-\tau)\theta'`.

The element-wise work (bias plus ReLU, ReLU backward fused with the bias gradient, optimiser
steps, soft update, finiteness check) runs in small Numba kernels, plain Python under
``@njit``, each also usable uncompiled through ``.py_func``. Matrix products go to BLAS
through ``numpy.matmul`` with preallocated, contiguous outputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "ACTIVATIONS",
    "MLP",
    "Adam",
    "Adamax",
    "Gradients",
    "Tape",
    "all_finite",
    "soft_update",
]

ACTIVATIONS = ("relu", "tanh", "identity")
_RELU, _TANH, _IDENTITY = 0, 1, 2
_CODES = {"relu": _RELU, "tanh": _TANH, "identity": _IDENTITY}
_DTYPES = (np.dtype(np.float64), np.dtype(np.float32))
_BIG = {dt: dt.type(np.finfo(dt).max) for dt in _DTYPES}  # largest finite value per dtype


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
# Validation helpers
# --------------------------------------------------------------------------------------------


def _as_dtype(dtype: object, name: str = "dtype") -> np.dtype:
    try:
        dt = np.dtype(dtype)
    except TypeError as exc:
        raise TypeError(f"{name} must be float64 or float32, got {dtype!r}") from exc
    if dt not in _DTYPES:
        raise ValueError(f"{name} must be float64 or float32, got {dt}")
    return dt


def _check_rng(rng: object) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")


def _check_flat(x: object, name: str, size: int, dtype: np.dtype) -> np.ndarray:
    if not isinstance(x, np.ndarray):
        raise TypeError(f"{name} must be a numpy array, got {type(x).__name__}")
    if x.dtype != dtype:
        raise TypeError(f"{name} must have dtype {dtype}, got {x.dtype}")
    if x.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {x.shape}")
    if not x.flags.c_contiguous:
        raise ValueError(f"{name} must be C-contiguous")
    return x


def _positive_int(value: object, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def _init_scale(value: object, name: str) -> float | str:
    if isinstance(value, str):
        if value != "fan_in":
            raise ValueError(f"{name} must be 'fan_in' or a positive float, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise TypeError(f"{name} must be 'fan_in' or a positive float, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be 'fan_in' or a positive float, got {value!r}")
    return float(value)


def all_finite(x: np.ndarray) -> bool:
    """Return True if every element of the float array ``x`` is finite (one fused pass)."""
    if not isinstance(x, np.ndarray) or x.dtype not in _DTYPES:
        raise TypeError("x must be a float64 or float32 numpy array")
    return bool(nn_all_finite(np.ascontiguousarray(x).reshape(-1), _BIG[x.dtype]))


def soft_update(target: np.ndarray, source: np.ndarray, tau: float) -> None:
    r"""Polyak averaging in place: :math:`\theta' \leftarrow \tau\,\theta + (1-\tau)\,\theta'`.

    ``target`` and ``source`` are flat parameter vectors of the same size and dtype;
    ``0 <= tau <= 1``. Evaluated element-wise as ``tau * source + (1 - tau) * target`` with
    ``tau`` and ``1 - tau`` rounded to the dtype.
    """
    if not isinstance(target, np.ndarray):
        raise TypeError("target must be a numpy array")
    _as_dtype(target.dtype, "target dtype")
    _check_flat(target, "target", target.size, target.dtype)
    _check_flat(source, "source", target.size, target.dtype)
    if not (isinstance(tau, int | float | np.floating) and 0.0 <= float(tau) <= 1.0):
        raise ValueError(f"tau must be a float in [0, 1], got {tau!r}")
    t = target.dtype.type
    nn_soft_update(target, source, t(tau), t(1.0 - float(tau)))


# --------------------------------------------------------------------------------------------
# Tape and gradients
# --------------------------------------------------------------------------------------------


class Gradients(NamedTuple):
    """What :meth:`MLP.backward` returns. Arrays are views into the tape (valid until its
    next use); entries that were not requested are None."""

    params: np.ndarray | None
    """Flat gradient with the layout of ``MLP.params``."""
    input: np.ndarray | None
    """Gradient with respect to the input ``x``, shape ``(n, sizes[0])``."""
    side: np.ndarray | None
    """Gradient with respect to the side input, shape ``(n, side_dim)``."""


class Tape:
    """Preallocated forward activations and backward deltas of one MLP architecture.

    A tape holds room for up to ``capacity`` rows. :meth:`MLP.forward` writes the layer
    outputs into it (and keeps references to the inputs, which must not be modified before
    the matching :meth:`MLP.backward`); :meth:`MLP.backward` reads them and writes the
    deltas and gradients into it. A tape belongs to one architecture and records which
    network last ran forward on it. Create tapes with :meth:`MLP.tape`.
    """

    __slots__ = (
        "capacity",
        "n",
        "net",
        "x",
        "side",
        "partial",
        "h",
        "g",
        "tmp",
        "base",
        "gx",
        "gside",
        "grad",
        "gw_main",
        "gw_side",
        "gb",
        "_key",
    )

    def __init__(self, net: MLP, capacity: int) -> None:
        capacity = _positive_int(capacity, "capacity")
        dt = net.dtype
        widths = net.sizes[1:]
        self._key = net._key
        self.capacity = capacity
        self.n = 0
        self.net: MLP | None = None
        self.x: np.ndarray | None = None
        self.side: np.ndarray | None = None
        self.partial = False
        self.h = [np.zeros((capacity, w), dt) for w in widths]
        self.g = [np.zeros((capacity, w), dt) for w in widths]
        self.tmp = [np.zeros((capacity, w), dt) for w in widths]
        self.base = np.zeros((capacity, widths[net.side_layer]), dt)
        self.gx = np.zeros((capacity, net.sizes[0]), dt)
        self.gside = np.zeros((capacity, net.side_dim), dt)
        self.grad = np.zeros(net.n_params, dt)
        self.gw_main, self.gw_side, self.gb = net._views(self.grad)


# --------------------------------------------------------------------------------------------
# MLP
# --------------------------------------------------------------------------------------------


class MLP:
    """A multilayer perceptron with hand-written backpropagation (see the module docstring).

    Parameters
    ----------
    sizes
        Layer widths ``(d_0, d_1, ..., d_L)``: input width, hidden widths, output width.
    activations
        One of ``"relu"``, ``"tanh"``, ``"identity"`` per layer (``L`` entries).
    rng
        ``numpy.random.Generator`` for the initial weights.
    side_dim
        Width of the optional side input (0 for none).
    side_layer
        Index of the layer whose input the side input is concatenated to (``0 <= side_layer
        < L``); 0 is the network input, 1 the output of the first hidden layer.
    hidden_init, final_init
        Half-width of the uniform initialisation of the hidden layers and of the final layer:
        ``"fan_in"`` for ``1/sqrt(fan_in)`` or a positive float. Defaults: ``"fan_in"`` and
        ``3e-3`` (original DDPG).
    dtype
        ``float64`` (default) or ``float32``.
    """

    def __init__(
        self,
        sizes: Sequence[int],
        activations: Sequence[str],
        rng: np.random.Generator,
        *,
        side_dim: int = 0,
        side_layer: int = 0,
        hidden_init: float | str = "fan_in",
        final_init: float | str = 3e-3,
        dtype: type | np.dtype = np.float64,
    ) -> None:
        _check_rng(rng)
        hidden_init = _init_scale(hidden_init, "hidden_init")
        final_init = _init_scale(final_init, "final_init")
        self._setup(sizes, activations, side_dim, side_layer, _as_dtype(dtype), None)
        self._initialize(rng, hidden_init, final_init)

    # -- construction -----------------------------------------------------------------------

    def _setup(
        self,
        sizes: Sequence[int],
        activations: Sequence[str],
        side_dim: int,
        side_layer: int,
        dtype: np.dtype,
        params: np.ndarray | None,
    ) -> None:
        if isinstance(sizes, str | bytes) or not isinstance(sizes, Sequence):
            raise TypeError("sizes must be a sequence of ints")
        if len(sizes) < 2:
            raise ValueError(f"sizes must have at least 2 entries, got {len(sizes)}")
        sizes = tuple(_positive_int(s, "sizes[i]") for s in sizes)
        n_layers = len(sizes) - 1
        if isinstance(activations, str) or not isinstance(activations, Sequence):
            raise TypeError("activations must be a sequence of names")
        if len(activations) != n_layers:
            raise ValueError(
                f"activations must have {n_layers} entries (one per layer), got {len(activations)}"
            )
        for a in activations:
            if a not in _CODES:
                raise ValueError(f"activations entries must be one of {ACTIVATIONS}, got {a!r}")
        side_dim = _positive_int(side_dim, "side_dim", minimum=0)
        side_layer = _positive_int(side_layer, "side_layer", minimum=0)
        if side_layer >= n_layers:
            raise ValueError(f"side_layer must be in [0, {n_layers - 1}], got {side_layer}")
        self._sizes = sizes
        self._activations = tuple(activations)
        self._codes = tuple(_CODES[a] for a in activations)
        self._side_dim = side_dim
        self._side_layer = side_layer
        self._dtype = dtype
        self._n_layers = n_layers
        self._key = (sizes, self._activations, side_dim, side_layer, dtype)
        fan_in = [sizes[l] + (side_dim if l == side_layer else 0) for l in range(n_layers)]
        self._fan_in = tuple(fan_in)
        layout = []
        offset = 0
        for l in range(n_layers):
            w_shape = (fan_in[l], sizes[l + 1])
            layout.append((f"W{l}", offset, w_shape))
            offset += w_shape[0] * w_shape[1]
            layout.append((f"b{l}", offset, (sizes[l + 1],)))
            offset += sizes[l + 1]
        self._layout = tuple(layout)
        self._n_params = offset
        if params is None:
            params = np.zeros(offset, dtype)
        self._params = params
        self._w_main, self._w_side, self._b = self._views(params)
        self._w = [params[o : o + s[0] * s[1]].reshape(s) for (_, o, s) in layout[0::2]]

    def _views(self, flat: np.ndarray) -> tuple[list, list, list]:
        """Per-layer views ``(W^h, W^s, b)`` into a flat vector with this layout."""
        w_main, w_side, b = [], [], []
        for l in range(self._n_layers):
            _, ow, shape = self._layout[2 * l]
            _, ob, _ = self._layout[2 * l + 1]
            w = flat[ow : ow + shape[0] * shape[1]].reshape(shape)
            main = self._sizes[l]
            w_main.append(w[:main])
            w_side.append(w[main:])
            b.append(flat[ob : ob + shape[1]])
        return w_main, w_side, b

    def _initialize(self, rng: np.random.Generator, hidden_init, final_init) -> None:
        for l in range(self._n_layers):
            spec = final_init if l == self._n_layers - 1 else hidden_init
            scale = 1.0 / np.sqrt(self._fan_in[l]) if spec == "fan_in" else float(spec)
            w = rng.uniform(-scale, scale, size=self._w[l].shape)
            b = rng.uniform(-scale, scale, size=self._b[l].shape)
            self._w[l][...] = w
            self._b[l][...] = b

    def initialize(
        self,
        rng: np.random.Generator,
        *,
        hidden_init: float | str = "fan_in",
        final_init: float | str = 3e-3,
    ) -> None:
        """Redraw all parameters in place (see the module docstring for the scheme)."""
        _check_rng(rng)
        self._initialize(
            rng, _init_scale(hidden_init, "hidden_init"), _init_scale(final_init, "final_init")
        )

    @classmethod
    def from_params(
        cls,
        sizes: Sequence[int],
        activations: Sequence[str],
        params: np.ndarray,
        *,
        side_dim: int = 0,
        side_layer: int = 0,
        copy: bool = True,
    ) -> MLP:
        """Build a network from a flat parameter vector (no rng). The dtype is that of
        ``params``. With ``copy=False`` the network uses ``params`` itself as storage."""
        if not isinstance(params, np.ndarray):
            raise TypeError(f"params must be a numpy array, got {type(params).__name__}")
        dtype = _as_dtype(params.dtype, "params dtype")
        net = cls.__new__(cls)
        net._setup(sizes, activations, side_dim, side_layer, dtype, None)
        _check_flat(params, "params", net.n_params, dtype)
        if copy:
            net._params[...] = params
        else:
            net._setup(sizes, activations, side_dim, side_layer, dtype, params)
        return net

    @classmethod
    def from_weights(
        cls,
        weights: Sequence[tuple[np.ndarray, np.ndarray]],
        activations: Sequence[str],
        *,
        side_dim: int = 0,
        side_layer: int = 0,
        dtype: type | np.dtype | None = None,
    ) -> MLP:
        """Build a network from explicit ``[(W_0, b_0), ..., (W_{L-1}, b_{L-1})]`` (no rng).

        ``W_l`` has shape ``(fan_in_l, width_l)`` with the side rows last at ``side_layer``.
        The dtype defaults to that of ``W_0``.
        """
        if not isinstance(weights, Sequence) or len(weights) == 0:
            raise TypeError("weights must be a non-empty sequence of (W, b) pairs")
        arrays = [(np.asarray(w), np.asarray(b)) for (w, b) in weights]
        dt = _as_dtype(arrays[0][0].dtype if dtype is None else dtype)
        for l, (w, b) in enumerate(arrays):
            if w.ndim != 2 or b.ndim != 1 or b.shape[0] != w.shape[1]:
                raise ValueError(f"weights[{l}] must be (W of shape (i, o), b of shape (o,))")
        first = arrays[0][0].shape[0] - (side_dim if side_layer == 0 else 0)
        sizes = [first] + [w.shape[1] for (w, _) in arrays]
        net = cls.__new__(cls)
        net._setup(sizes, activations, side_dim, side_layer, dt, None)
        for l, (w, b) in enumerate(arrays):
            if w.shape != net._w[l].shape:
                raise ValueError(f"weights[{l}] W must have shape {net._w[l].shape}, got {w.shape}")
            net._w[l][...] = w
            net._b[l][...] = b
        return net

    # -- properties ------------------------------------------------------------------------

    @property
    def sizes(self) -> tuple[int, ...]:
        """Layer widths ``(d_0, ..., d_L)``."""
        return self._sizes

    @property
    def activations(self) -> tuple[str, ...]:
        """Activation name of each layer."""
        return self._activations

    @property
    def side_dim(self) -> int:
        """Width of the side input (0 if none)."""
        return self._side_dim

    @property
    def side_layer(self) -> int:
        """Layer whose input the side input joins."""
        return self._side_layer

    @property
    def dtype(self) -> np.dtype:
        """Dtype of parameters and of every buffer."""
        return self._dtype

    @property
    def n_params(self) -> int:
        """Number of parameters."""
        return self._n_params

    @property
    def params(self) -> np.ndarray:
        """The live flat parameter vector (writing to it changes the network)."""
        return self._params

    def get_params(self) -> np.ndarray:
        """A copy of the flat parameter vector."""
        return self._params.copy()

    def set_params(self, params: np.ndarray) -> None:
        """Copy a flat parameter vector (same size and dtype) into the network."""
        _check_flat(np.asarray(params), "params", self._n_params, self._dtype)
        self._params[...] = params

    def layout(self) -> list[tuple[str, int, tuple[int, ...]]]:
        """``[(name, offset, shape), ...]``: where ``W_l`` and ``b_l`` sit in ``params``."""
        return list(self._layout)

    def weights(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Copies of ``[(W_0, b_0), ...]`` (side rows last in ``W_{side_layer}``)."""
        return [(w.copy(), b.copy()) for w, b in zip(self._w, self._b, strict=True)]

    def weight_mask(self) -> np.ndarray:
        """Flat vector with 1 on weight entries and 0 on bias entries (for L2 decay)."""
        mask = np.zeros(self._n_params, self._dtype)
        for name, offset, shape in self._layout:
            if name.startswith("W"):
                mask[offset : offset + shape[0] * shape[1]] = 1
        return mask

    def tape(self, capacity: int) -> Tape:
        """A new :class:`Tape` with room for ``capacity`` rows."""
        return Tape(self, capacity)

    def __reduce__(self):
        # Pickle the flat vector only; the per-layer views are rebuilt on load (pickling
        # them would copy each view separately and break the sharing).
        return (
            _rebuild_mlp,
            (self._sizes, self._activations, self._side_dim, self._side_layer, self._params),
        )

    def __repr__(self) -> str:
        side = f", side_dim={self._side_dim}, side_layer={self._side_layer}"
        return (
            f"MLP(sizes={self._sizes}, activations={self._activations}"
            f"{side if self._side_dim else ''}, dtype={self._dtype})"
        )

    # -- forward / backward ----------------------------------------------------------------

    def _check_batch(self, x: object, name: str, width: int) -> np.ndarray:
        if not isinstance(x, np.ndarray):
            raise TypeError(f"{name} must be a numpy array, got {type(x).__name__}")
        if x.dtype != self._dtype:
            raise TypeError(f"{name} must have dtype {self._dtype}, got {x.dtype}")
        if x.ndim != 2 or x.shape[1] != width or x.shape[0] < 1:
            raise ValueError(f"{name} must have shape (n >= 1, {width}), got {x.shape}")
        return x

    def _check_tape(self, tape: object, n: int) -> Tape:
        if not isinstance(tape, Tape) or tape._key != self._key:
            raise TypeError("tape must be a Tape made by a network of this architecture")
        if n > tape.capacity:
            raise ValueError(f"the batch has {n} rows, more than the tape capacity {tape.capacity}")
        return tape

    def _check_side(self, side: object, n: int) -> np.ndarray | None:
        if self._side_dim:
            if side is None:
                raise ValueError(f"side must be given (side_dim={self._side_dim})")
            side = self._check_batch(side, "side", self._side_dim)
            if side.shape[0] != n:
                raise ValueError(f"side must have {n} rows like x, got {side.shape[0]}")
            return side
        if side is not None:
            raise ValueError("side must be None for a network without side input")
        return None

    def forward(
        self,
        x: np.ndarray,
        side: np.ndarray | None = None,
        tape: Tape | None = None,
        *,
        keep_base: bool = False,
    ) -> np.ndarray:
        r"""Output ``h_{L-1}`` for a batch ``x`` of shape ``(n, sizes[0])``.

        ``side`` (shape ``(n, side_dim)``) is required exactly when ``side_dim > 0``. With a
        ``tape`` the activations are kept for :meth:`backward` and the result is a view into
        the tape; without one a fresh tape is used. ``keep_base`` also keeps the main-input
        product :math:`h\,W^h` of the side layer, for :meth:`forward_side`.
        """
        x = self._check_batch(x, "x", self._sizes[0])
        n = x.shape[0]
        side = self._check_side(side, n)
        tape = Tape(self, n) if tape is None else self._check_tape(tape, n)
        return self._forward(x, side, tape, keep_base)

    def forward_side(self, side: np.ndarray, base: Tape, tape: Tape) -> np.ndarray:
        r"""Output for the inputs of ``base`` but a new side input, reusing the layers below
        the side layer and the product :math:`h\,W^h` kept by ``forward(..., keep_base=True)``
        into ``base`` (with these parameters, which must not have changed since).

        The result tape supports :meth:`backward` with ``params=False, wrt_input=False`` only.
        """
        if not self._side_dim:
            raise ValueError("forward_side needs a network with a side input")
        if not isinstance(base, Tape) or base.net is not self or base.partial != "base":
            raise ValueError("base must hold a forward pass of this network with keep_base=True")
        tape = self._check_tape(tape, base.n)
        if tape is base:
            raise ValueError("tape must differ from base")
        side = self._check_side(side, base.n)
        return self._forward_side(side, base, tape)

    def _forward(
        self, x: np.ndarray, side: np.ndarray | None, tape: Tape, keep_base: bool = False
    ) -> np.ndarray:
        n = x.shape[0]
        tape.n = n
        tape.x = x
        tape.side = side
        tape.net = self
        tape.partial = "base" if keep_base else False
        sl = self._side_layer if self._side_dim else -1
        h = x
        for l in range(self._n_layers):
            z = tape.h[l][:n]
            code = self._codes[l]
            if l == sl and code == _RELU:
                p = tape.base[:n] if keep_base else z
                np.matmul(h, self._w_main[l], out=p)
                nn_side_bias_relu(p, side, self._w_side[l], self._b[l], z)
            else:
                np.matmul(h, self._w_main[l], out=z)
                if l == sl:
                    if keep_base:
                        np.copyto(tape.base[:n], z)
                    self._finish_layer(l, z, side, tape.tmp[l][:n])
                elif code == _RELU:
                    nn_bias_relu(z, self._b[l])
                else:
                    self._finish_layer(l, z, None, None)
            h = z
        return h

    def _finish_layer(
        self, l: int, z: np.ndarray, side: np.ndarray | None, tmp: np.ndarray | None
    ) -> None:
        """Add the side term (if any) and the bias to ``z``, then tanh if the layer has it
        (ReLU layers go through the fused kernels)."""
        if side is not None:
            np.matmul(side, self._w_side[l], out=tmp)
            np.add(z, tmp, out=z)
        np.add(z, self._b[l], out=z)
        if self._codes[l] == _TANH:
            np.tanh(z, out=z)

    def _forward_side(self, side: np.ndarray, base: Tape, tape: Tape) -> np.ndarray:
        n = base.n
        sl = self._side_layer
        tape.n = n
        tape.x = base.x
        tape.side = side
        tape.net = self
        tape.partial = "side"
        z = tape.h[sl][:n]
        if self._codes[sl] == _RELU:
            nn_side_bias_relu(base.base[:n], side, self._w_side[sl], self._b[sl], z)
        else:
            np.copyto(z, base.base[:n])
            self._finish_layer(sl, z, side, tape.tmp[sl][:n])
        h = z
        for l in range(sl + 1, self._n_layers):
            z = tape.h[l][:n]
            np.matmul(h, self._w_main[l], out=z)
            if self._codes[l] == _RELU:
                nn_bias_relu(z, self._b[l])
            else:
                self._finish_layer(l, z, None, None)
            h = z
        return h

    def backward(
        self,
        tape: Tape,
        grad_output: np.ndarray,
        *,
        params: bool = True,
        wrt_input: bool = False,
        wrt_side: bool = False,
    ) -> Gradients:
        """Backpropagate ``grad_output = d loss / d output`` (shape ``(n, sizes[-1])``)
        through the forward pass recorded in ``tape`` by this network.

        Computes the parameter gradient if ``params``, the gradient with respect to the
        input if ``wrt_input`` and with respect to the side input if ``wrt_side``, and nothing
        else: without ``params`` and ``wrt_input`` the pass stops at the side layer.
        """
        if not isinstance(tape, Tape) or tape.net is not self or tape.n == 0:
            raise ValueError("tape must hold a forward pass of this network")
        if not (params or wrt_input or wrt_side):
            raise ValueError("at least one of params, wrt_input, wrt_side must be True")
        if wrt_side and not self._side_dim:
            raise ValueError("wrt_side needs a network with a side input")
        if tape.partial == "side" and (params or wrt_input):
            raise ValueError("a forward_side tape supports wrt_side gradients only")
        g = self._check_batch(grad_output, "grad_output", self._sizes[-1])
        if g.shape[0] != tape.n:
            raise ValueError(f"grad_output must have {tape.n} rows, got {g.shape[0]}")
        self._backward(tape, g, params, wrt_input, wrt_side)
        n = tape.n
        return Gradients(
            tape.grad if params else None,
            tape.gx[:n] if wrt_input else None,
            tape.gside[:n] if wrt_side else None,
        )

    def _backward(
        self, tape: Tape, grad_output: np.ndarray, params: bool, wrt_input: bool, wrt_side: bool
    ) -> None:
        n = tape.n
        last = self._n_layers - 1
        sl = self._side_layer if self._side_dim else -1
        stop = 0 if (params or wrt_input) else sl
        g = tape.g[last][:n]
        np.copyto(g, grad_output)
        masked = False  # whether g already holds d loss / d z_l
        for l in range(last, stop - 1, -1):
            code = self._codes[l]
            # d loss / d h_l  ->  d loss / d z_l (and the bias gradient)
            if not masked:
                if code == _RELU:
                    nn_relu_backward(g, tape.h[l][:n], tape.gb[l], params)
                else:
                    if code == _TANH:
                        h = tape.h[l][:n]
                        t = tape.tmp[l][:n]
                        np.multiply(h, h, out=t)
                        np.subtract(1, t, out=t)
                        np.multiply(g, t, out=g)
                    if params:
                        np.add.reduce(g, axis=0, out=tape.gb[l])
            masked = False
            if params:
                h_in = tape.h[l - 1][:n] if l > 0 else tape.x
                np.matmul(h_in.T, g, out=tape.gw_main[l])
                if l == sl:
                    np.matmul(tape.side.T, g, out=tape.gw_side[l])
            if wrt_side and l == sl:
                np.matmul(g, self._w_side[l].T, out=tape.gside[:n])
            if l > stop:
                g_prev = tape.g[l - 1][:n]
                if self._sizes[l + 1] == 1 and self._codes[l - 1] == _RELU:
                    # width-1 layer: g W^T is an outer product; fuse it with ReLU' below
                    nn_outer_relu_backward(
                        g[:, 0],
                        self._w_main[l][:, 0],
                        tape.h[l - 1][:n],
                        g_prev,
                        tape.gb[l - 1],
                        params,
                    )
                    masked = True
                else:
                    np.matmul(g, self._w_main[l].T, out=g_prev)
                g = g_prev
            elif l == 0 and wrt_input:
                np.matmul(g, self._w_main[0].T, out=tape.gx[:n])


def _rebuild_mlp(sizes, activations, side_dim, side_layer, params) -> MLP:
    return MLP.from_params(sizes, activations, params, side_dim=side_dim, side_layer=side_layer)


# --------------------------------------------------------------------------------------------
# Optimisers
# --------------------------------------------------------------------------------------------


class _Optimizer:
    """Shared validation and state handling of :class:`Adamax` and :class:`Adam`."""

    _state_names: tuple[str, str] = ("m", "u")
    _name = "optimizer"

    def __init__(
        self,
        size: int,
        lr: float,
        *,
        beta1: float = 0.9,
        beta2: float = 0.999,
        eps: float = 1e-8,
        weight_decay: float = 0.0,
        decay_mask: np.ndarray | None = None,
        dtype: type | np.dtype = np.float64,
    ) -> None:
        size = _positive_int(size, "size")
        dt = _as_dtype(dtype)
        for name, value, lo_closed in (
            ("lr", lr, False),
            ("beta1", beta1, True),
            ("beta2", beta2, True),
            ("eps", eps, False),
        ):
            hi = 1.0 if name.startswith("beta") else np.inf
            ok = isinstance(value, int | float | np.floating) and (
                (0.0 <= value if lo_closed else 0.0 < value) and value < hi
            )
            if not ok:
                interval = f"{'[' if lo_closed else '('}0, {hi})"
                raise ValueError(f"{name} must be a float in {interval}, got {value!r}")
        if not isinstance(weight_decay, int | float | np.floating) or not (
            0.0 <= weight_decay < np.inf
        ):
            raise ValueError(f"weight_decay must be a float >= 0, got {weight_decay!r}")
        if decay_mask is None:
            mask = np.ones(size if weight_decay else 1, dt)
        else:
            mask = np.ascontiguousarray(decay_mask, dtype=dt)
            if mask.shape != (size,):
                raise ValueError(f"decay_mask must have shape ({size},), got {mask.shape}")
        self._size = size
        self._dtype = dt
        self.lr = float(lr)
        self.beta1 = float(beta1)
        self.beta2 = float(beta2)
        self.eps = float(eps)
        self.weight_decay = float(weight_decay)
        self._mask = mask
        self._s1 = np.zeros(size, dt)
        self._s2 = np.zeros(size, dt)
        self.t = 0
        s = dt.type
        self._c = dict(
            beta1=s(self.beta1),
            one_minus_beta1=s(1.0 - self.beta1),
            beta2=s(self.beta2),
            one_minus_beta2=s(1.0 - self.beta2),
            eps=s(self.eps),
            weight_decay=s(self.weight_decay),
            tiny=s(np.finfo(dt).tiny),
        )

    @property
    def size(self) -> int:
        """Number of parameters."""
        return self._size

    @property
    def dtype(self) -> np.dtype:
        """Dtype of the state and of the parameters it updates."""
        return self._dtype

    def step(
        self,
        params: np.ndarray,
        grad: np.ndarray,
        *,
        average: np.ndarray | None = None,
        tau: float | None = None,
    ) -> None:
        """One step in place on the flat ``params`` with gradient ``grad``; ``t`` += 1.

        With ``average`` (a flat vector like ``params``) and ``tau``, the same pass also
        performs :func:`soft_update` ``average <- tau * params_new + (1 - tau) * average``.
        """
        _check_flat(params, "params", self._size, self._dtype)
        _check_flat(grad, "grad", self._size, self._dtype)
        if average is None:
            if tau is not None:
                raise ValueError("tau is only used together with average")
            self._step(params, grad, None, 0.0)
            return
        _check_flat(average, "average", self._size, self._dtype)
        if tau is None or not (isinstance(tau, int | float | np.floating) and 0 <= tau <= 1):
            raise ValueError(f"tau must be a float in [0, 1] when average is given, got {tau!r}")
        self._step(params, grad, average, float(tau))

    def _step(
        self, params: np.ndarray, grad: np.ndarray, average: np.ndarray | None, tau: float
    ) -> None:  # pragma: no cover
        raise NotImplementedError

    def state_dict(self) -> dict[str, np.ndarray]:
        """Copies of the moment vectors and the step count ``t`` (int64)."""
        a, b = self._state_names
        return {a: self._s1.copy(), b: self._s2.copy(), "t": np.int64(self.t)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore a :meth:`state_dict` (validated first; on error nothing changes)."""
        a, b = self._state_names
        for key in (a, b, "t"):
            if key not in state:
                raise ValueError(f"{self._name} state is missing {key!r}")
        s1 = _check_flat(np.asarray(state[a]), f"{self._name} state {a!r}", self._size, self._dtype)
        s2 = _check_flat(np.asarray(state[b]), f"{self._name} state {b!r}", self._size, self._dtype)
        t = np.asarray(state["t"])
        if t.shape != () or t.dtype.kind not in "iu" or int(t) < 0:
            raise ValueError(f"{self._name} state 't' must be an integer >= 0")
        self._s1[...] = s1
        self._s2[...] = s2
        self.t = int(t)


class Adamax(_Optimizer):
    r"""Adamax (Kingma & Ba 2015, Alg. 2), the optimiser of the paper.

    With gradient :math:`g_t` (plus :math:`\lambda\,\mathrm{mask}\odot\theta_{t-1}` when
    ``weight_decay`` :math:`=\lambda > 0`), step :math:`t = 1, 2, \dots`:

    .. math::

        m_t = \beta_1 m_{t-1} + (1-\beta_1)\, g_t, \qquad
        u_t = \max(\beta_2 u_{t-1},\ |g_t|), \qquad
        \theta_t = \theta_{t-1} - \frac{\alpha}{1-\beta_1^t}\,\frac{m_t}{u_t + \epsilon}.

    :math:`m_0 = u_0 = 0`. The :math:`\epsilon` in the denominator follows the TensorFlow and
    Keras implementations (PyTorch instead takes :math:`\max(\beta_2 u, |g| + \epsilon)`); it
    keeps coordinates whose gradient has always been 0 at rest. The step size
    :math:`\alpha/(1-\beta_1^t)` is computed in float64 and rounded to the dtype.
    Defaults :math:`\beta_1 = 0.9`, :math:`\beta_2 = 0.999`, :math:`\epsilon = 10^{-8}`.
    State: ``m``, ``u``, ``t``.

    Subnormal moments are flushed: an :math:`m_t` or :math:`u_t` whose magnitude is below the
    smallest normal number of the dtype (:math:`2^{-126}` in float32, :math:`2^{-1022}` in
    float64) is set to 0. A coordinate whose gradient stays 0 (a dead ReLU) would otherwise
    never reach 0, because :math:`\beta_1 \cdot 2^{-149}` rounds back to :math:`2^{-149}`, and
    every later step would do slow subnormal arithmetic on it. The flush changes
    :math:`\theta` only when :math:`|\theta|` is itself below about :math:`10^{-30}`.
    """

    _state_names = ("m", "u")
    _name = "Adamax"

    @property
    def m(self) -> np.ndarray:
        """First moment :math:`m_t` (live)."""
        return self._s1

    @property
    def u(self) -> np.ndarray:
        """Exponentially weighted infinity norm :math:`u_t` (live)."""
        return self._s2

    def _step(
        self, params: np.ndarray, grad: np.ndarray, average: np.ndarray | None, tau: float
    ) -> None:
        self.t += 1
        c = self._c
        s = self._dtype.type
        lr_t = s(self.lr / (1.0 - self.beta1**self.t))
        nn_adamax_step(
            params,
            grad,
            self._s1,
            self._s2,
            lr_t,
            c["beta1"],
            c["one_minus_beta1"],
            c["beta2"],
            c["eps"],
            c["weight_decay"],
            self._mask,
            self._mask if average is None else average,
            s(tau),
            s(1.0 - tau),
            average is not None,
            c["tiny"],
        )


class Adam(_Optimizer):
    r"""Adam (Kingma & Ba 2015, Alg. 1).

    With gradient :math:`g_t` (plus :math:`\lambda\,\mathrm{mask}\odot\theta_{t-1}` when
    ``weight_decay`` :math:`=\lambda > 0`), step :math:`t = 1, 2, \dots`:

    .. math::

        m_t = \beta_1 m_{t-1} + (1-\beta_1)\, g_t, \qquad
        v_t = \beta_2 v_{t-1} + (1-\beta_2)\, g_t^2,

        \hat m_t = m_t / (1-\beta_1^t), \qquad \hat v_t = v_t / (1-\beta_2^t), \qquad
        \theta_t = \theta_{t-1} - \alpha\, \hat m_t / (\sqrt{\hat v_t} + \epsilon).

    Evaluated as ``theta -= (lr / (1 - beta1**t)) * m / (sqrt(v) / sqrt(1 - beta2**t) + eps)``
    with the two bias factors computed in float64 and rounded to the dtype.
    Defaults :math:`\beta_1 = 0.9`, :math:`\beta_2 = 0.999`, :math:`\epsilon = 10^{-8}`.
    State: ``m``, ``v``, ``t``. Subnormal moments are flushed to 0 as in :class:`Adamax`.
    """

    _state_names = ("m", "v")
    _name = "Adam"

    @property
    def m(self) -> np.ndarray:
        """First moment :math:`m_t` (live)."""
        return self._s1

    @property
    def v(self) -> np.ndarray:
        """Second moment :math:`v_t` (live)."""
        return self._s2

    def _step(
        self, params: np.ndarray, grad: np.ndarray, average: np.ndarray | None, tau: float
    ) -> None:
        self.t += 1
        c = self._c
        s = self._dtype.type
        step_size = s(self.lr / (1.0 - self.beta1**self.t))
        sqrt_bias2 = s(np.sqrt(1.0 - self.beta2**self.t))
        nn_adam_step(
            params,
            grad,
            self._s1,
            self._s2,
            step_size,
            c["beta1"],
            c["one_minus_beta1"],
            c["beta2"],
            c["one_minus_beta2"],
            c["eps"],
            sqrt_bias2,
            c["weight_decay"],
            self._mask,
            self._mask if average is None else average,
            s(tau),
            s(1.0 - tau),
            average is not None,
            c["tiny"],
        )
