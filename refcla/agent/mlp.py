r"""Multilayer perceptrons with hand-written backpropagation (:class:`MLP`, :class:`Tape`).

This module knows nothing about reinforcement learning: it provides the networks that
:mod:`refcla.agent.ddpg` assembles into an actor and a critic. The element-wise work runs in
the kernels of :mod:`refcla.agent.nn_kernels`; matrix products go to BLAS through
``numpy.matmul`` with preallocated, contiguous outputs.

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
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from refcla.agent.nn_kernels import (
    as_dtype,
    check_flat,
    nn_bias_relu,
    nn_outer_relu_backward,
    nn_relu_backward,
    nn_side_bias_relu,
)
from refcla.agent.tape import Gradients, Tape
from refcla.checks import check_int, check_rng, is_real, show

__all__ = ["ACTIVATIONS", "MLP", "Gradients", "Tape"]

ACTIVATIONS = ("relu", "tanh", "identity")
_RELU, _TANH, _IDENTITY = 0, 1, 2
_CODES = {"relu": _RELU, "tanh": _TANH, "identity": _IDENTITY}


def _init_scale(value: object, name: str) -> float | str:
    """``"fan_in"`` or a positive finite float: an initialisation half-width."""
    what = f"{name} must be 'fan_in' or a finite real number > 0"
    if isinstance(value, str):
        if value != "fan_in":
            raise ValueError(f"{what}, got {value!r}")
        return value
    if not is_real(value):
        raise TypeError(f"{what}, got {show(value)}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{what}, got {value!r}")
    return float(value)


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
        check_rng(rng)
        hidden_init = _init_scale(hidden_init, "hidden_init")
        final_init = _init_scale(final_init, "final_init")
        self._setup(sizes, activations, side_dim, side_layer, as_dtype(dtype), None)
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
        sizes = tuple(check_int(s, f"sizes[{i}]", 1) for i, s in enumerate(sizes))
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
        side_dim = check_int(side_dim, "side_dim", 0)
        side_layer = check_int(side_layer, "side_layer", 0, n_layers - 1)
        self._sizes = sizes
        self._activations = tuple(activations)
        self._codes = tuple(_CODES[a] for a in activations)
        self._side_dim = side_dim
        self._side_layer = side_layer
        self._dtype = dtype
        self._n_layers = n_layers
        self._architecture = (sizes, self._activations, side_dim, side_layer, dtype)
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
        self._w_main, self._w_side, self._b = self.layer_views(params)
        self._w = [params[o : o + s[0] * s[1]].reshape(s) for (_, o, s) in layout[0::2]]

    def layer_views(self, flat: np.ndarray) -> tuple[list, list, list]:
        """Per-layer views ``(W^h, W^s, b)`` (main rows, side rows, bias) into a flat vector
        with this network's layout (``flat`` is not checked)."""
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
        check_rng(rng)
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
        dtype = as_dtype(params.dtype, "params dtype")
        net = cls.__new__(cls)
        net._setup(sizes, activations, side_dim, side_layer, dtype, None)
        check_flat(params, "params", net.n_params, dtype)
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
        dt = as_dtype(arrays[0][0].dtype if dtype is None else dtype)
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
    def architecture(self) -> tuple:
        """``(sizes, activations, side_dim, side_layer, dtype)``: what a :class:`Tape` fits."""
        return self._architecture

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
        check_flat(np.asarray(params), "params", self._n_params, self._dtype)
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
        if not isinstance(tape, Tape) or tape.architecture != self._architecture:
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
        return self.forward_unchecked(x, side, tape, keep_base)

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
        return self.forward_side_unchecked(side, base, tape)

    def forward_unchecked(
        self, x: np.ndarray, side: np.ndarray | None, tape: Tape, keep_base: bool = False
    ) -> np.ndarray:
        """:meth:`forward` with its inputs already validated: ``x`` and ``side`` C-contiguous
        ``(n, ·)`` arrays of the network's dtype (``side`` None exactly without side input),
        ``tape`` of this architecture with capacity >= n. No checks, for hot paths
        (:class:`refcla.agent.ddpg.DDPG` validates a batch once)."""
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

    def forward_side_unchecked(self, side: np.ndarray, base: Tape, tape: Tape) -> np.ndarray:
        """:meth:`forward_side` with its inputs already validated (as :meth:`forward_side`
        checks them). No checks, for hot paths."""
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
        self.backward_unchecked(tape, g, params, wrt_input, wrt_side)
        n = tape.n
        return Gradients(
            tape.grad if params else None,
            tape.gx[:n] if wrt_input else None,
            tape.gside[:n] if wrt_side else None,
        )

    def backward_unchecked(
        self, tape: Tape, grad_output: np.ndarray, params: bool, wrt_input: bool, wrt_side: bool
    ) -> None:
        """:meth:`backward` with its inputs already validated (as :meth:`backward` checks
        them); the results are left in ``tape`` (``tape.grad``, ``tape.gx``, ``tape.gside``).
        No checks, for hot paths."""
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
