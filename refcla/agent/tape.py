"""The :class:`Tape` of an MLP's forward and backward pass, and the :class:`Gradients` it yields.

A tape is the preallocated working memory of :class:`refcla.agent.mlp.MLP` (see its module
docstring): layer outputs, deltas and a flat gradient with the network's parameter layout,
for batches of up to ``capacity`` rows, so that the hot path allocates nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from refcla.checks import check_int

if TYPE_CHECKING:
    from refcla.agent.mlp import MLP

__all__ = ["Gradients", "Tape"]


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
        "architecture",
    )

    def __init__(self, net: MLP, capacity: int) -> None:
        """Buffers for ``net``'s architecture (use :meth:`MLP.tape`)."""
        capacity = check_int(capacity, "capacity", 1)
        dt = net.dtype
        widths = net.sizes[1:]
        self.architecture = net.architecture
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
        self.gw_main, self.gw_side, self.gb = net.layer_views(self.grad)
