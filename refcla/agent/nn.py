"""The agent's neural-network toolkit, in one import: networks, optimisers and kernels.

This module gathers the public names of three modules, which a reader opens for the math:

- :mod:`refcla.agent.mlp`: :class:`MLP` with hand-written backpropagation (forward and
  backward formulas, parameter layout, initialisation), and :mod:`refcla.agent.tape` its
  preallocated :class:`Tape`;
- :mod:`refcla.agent.optim`: :class:`Adamax` (the paper's optimiser), :class:`Adam` and
  :func:`soft_update` (formulas, weight decay, the fused soft target update);
- :mod:`refcla.agent.nn_kernels`: the Numba kernels (``nn_*``, each plain Python usable
  through ``.py_func``) and the array checks the other two share.

The layer knows nothing about reinforcement learning; :mod:`refcla.agent.ddpg` assembles an
actor and a critic from it.
"""

from __future__ import annotations

from refcla.agent.mlp import ACTIVATIONS, MLP
from refcla.agent.nn_kernels import (
    DTYPES,
    FINITE_MAX,
    all_finite,
    nn_adam_step,
    nn_adamax_step,
    nn_all_finite,
    nn_bias_relu,
    nn_outer_relu_backward,
    nn_relu_backward,
    nn_side_bias_relu,
    nn_soft_update,
)
from refcla.agent.optim import Adam, Adamax, Optimizer, soft_update
from refcla.agent.tape import Gradients, Tape

__all__ = [
    "ACTIVATIONS",
    "DTYPES",
    "FINITE_MAX",
    "MLP",
    "Adam",
    "Adamax",
    "Gradients",
    "Optimizer",
    "Tape",
    "all_finite",
    "nn_adam_step",
    "nn_adamax_step",
    "nn_all_finite",
    "nn_bias_relu",
    "nn_outer_relu_backward",
    "nn_relu_backward",
    "nn_side_bias_relu",
    "nn_soft_update",
    "soft_update",
]
