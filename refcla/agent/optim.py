r"""The Adamax and Adam optimisers on flat parameter vectors, and the soft target update.

:class:`Adamax` (Kingma & Ba 2015, Alg. 2; the optimiser of the paper) and :class:`Adam`
(Kingma & Ba 2015, Alg. 1) work on a flat parameter vector; their formulas are in their
docstrings. An optional L2 weight decay :math:`\lambda` adds :math:`\lambda\,\theta` to the
gradient of the coordinates selected by a mask (the weights, not the biases), which is the
gradient of :math:`\tfrac{\lambda}{2}\lVert W \rVert^2` added to the loss (coupled L2, as in
DDPG; not decoupled AdamW decay).

:func:`soft_update` is Polyak averaging, :math:`\theta' \leftarrow \tau\theta + (1-\tau)\theta'`.

The steps run in the kernels of :mod:`refcla.agent.nn_kernels`.
"""

from __future__ import annotations

import numpy as np

from refcla.agent.nn_kernels import (
    as_dtype,
    check_flat,
    nn_adam_step,
    nn_adamax_step,
    nn_soft_update,
)
from refcla.checks import check_choice, check_int, check_real

__all__ = ["ADAMAX_EPS_PLACEMENTS", "Adam", "Adamax", "Optimizer", "soft_update"]

#: Where Adamax puts its ε (decision D10 and the ``adamax_eps`` convention, CV6):
#: ``denominator`` m/(u + ε) (TensorFlow/Keras, refcla's default), ``inside_max``
#: u = max(β₂u, |g| + ε), then m/u (PyTorch), or ``none``, m/u as in Kingma & Ba's Alg. 2,
#: which has no ε (a coordinate with u = 0, whose gradients were all 0, does not move).
ADAMAX_EPS_PLACEMENTS = ("denominator", "inside_max", "none")


def soft_update(target: np.ndarray, source: np.ndarray, tau: float) -> None:
    r"""Polyak averaging in place: :math:`\theta' \leftarrow \tau\,\theta + (1-\tau)\,\theta'`.

    ``target`` and ``source`` are flat parameter vectors of the same size and dtype;
    ``0 <= tau <= 1``. Evaluated element-wise as ``tau * source + (1 - tau) * target`` with
    ``tau`` and ``1 - tau`` rounded to the dtype.
    """
    if not isinstance(target, np.ndarray):
        raise TypeError("target must be a numpy array")
    as_dtype(target.dtype, "target dtype")
    check_flat(target, "target", target.size, target.dtype)
    check_flat(source, "source", target.size, target.dtype)
    check_real(tau, "tau", 0.0, 1.0)
    t = target.dtype.type
    nn_soft_update(target, source, t(tau), t(1.0 - float(tau)))


# --------------------------------------------------------------------------------------------
# Optimisers
# --------------------------------------------------------------------------------------------


class Optimizer:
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
        size = check_int(size, "size", 1)
        dt = as_dtype(dtype)
        check_real(lr, "lr", 0.0, low_open=True)
        check_real(beta1, "beta1", 0.0, 1.0, high_open=True)
        check_real(beta2, "beta2", 0.0, 1.0, high_open=True)
        check_real(eps, "eps", 0.0, low_open=True)
        check_real(weight_decay, "weight_decay", 0.0)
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
        check_flat(params, "params", self._size, self._dtype)
        check_flat(grad, "grad", self._size, self._dtype)
        if average is None:
            if tau is not None:
                raise ValueError("tau is only used together with average")
            self.step_unchecked(params, grad, None, 0.0)
            return
        check_flat(average, "average", self._size, self._dtype)
        if tau is None:
            raise ValueError("tau must be given together with average")
        self.step_unchecked(params, grad, average, check_real(tau, "tau", 0.0, 1.0))

    def step_unchecked(
        self, params: np.ndarray, grad: np.ndarray, average: np.ndarray | None, tau: float
    ) -> None:  # pragma: no cover
        """:meth:`step` with its inputs already validated: flat C-contiguous arrays of the
        optimiser's size and dtype, ``0 <= tau <= 1`` (``average=None`` for no soft update).
        For hot paths that checked them once (:meth:`refcla.agent.ddpg.DDPG.update`)."""
        raise NotImplementedError

    @property
    def moments(self) -> tuple[np.ndarray, np.ndarray]:
        """The two live moment vectors (``m, u`` of Adamax, ``m, v`` of Adam)."""
        return self._s1, self._s2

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
        s1 = check_flat(np.asarray(state[a]), f"{self._name} state {a!r}", self._size, self._dtype)
        s2 = check_flat(np.asarray(state[b]), f"{self._name} state {b!r}", self._size, self._dtype)
        t = np.asarray(state["t"])
        if t.shape != () or t.dtype.kind not in "iu" or int(t) < 0:
            raise ValueError(f"{self._name} state 't' must be an integer >= 0")
        self._s1[...] = s1
        self._s2[...] = s2
        self.t = int(t)


class Adamax(Optimizer):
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
        eps_placement: str = "denominator",
    ) -> None:
        check_choice(eps_placement, "eps_placement", ADAMAX_EPS_PLACEMENTS)
        super().__init__(
            size,
            lr,
            beta1=beta1,
            beta2=beta2,
            eps=eps,
            weight_decay=weight_decay,
            decay_mask=decay_mask,
            dtype=dtype,
        )
        self._eps_placement = eps_placement

    @property
    def eps_placement(self) -> str:
        """Where ε goes: ``denominator`` (default), ``inside_max`` or ``none``."""
        return self._eps_placement

    @eps_placement.setter
    def eps_placement(self, value: str) -> None:
        self._eps_placement = check_choice(value, "eps_placement", ADAMAX_EPS_PLACEMENTS)

    @property
    def m(self) -> np.ndarray:
        """First moment :math:`m_t` (live)."""
        return self._s1

    @property
    def u(self) -> np.ndarray:
        """Exponentially weighted infinity norm :math:`u_t` (live)."""
        return self._s2

    def step_unchecked(
        self, params: np.ndarray, grad: np.ndarray, average: np.ndarray | None, tau: float
    ) -> None:
        """:meth:`Optimizer.step` with its inputs already validated (no checks)."""
        self.t += 1
        c = self._c
        s = self._dtype.type
        lr_t = s(self.lr / (1.0 - self.beta1**self.t))
        if self._eps_placement != "denominator":
            self._alternative_step(params, grad, average, tau, lr_t)
            return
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

    def _alternative_step(
        self,
        params: np.ndarray,
        grad: np.ndarray,
        average: np.ndarray | None,
        tau: float,
        lr_t: np.floating,
    ) -> None:
        """The ``inside_max`` and ``none`` placements of ε, in NumPy (not a hot path).

        The same element-wise arithmetic as the kernel, in the same order and dtype,
        except where ε goes: ``inside_max`` u = max(β₂u, |g| + ε), θ −= lr_t·m/u;
        ``none`` u = max(β₂u, |g|), θ −= lr_t·m/u where u > 0 (u = 0 only when every
        gradient so far was 0, so m = 0 too and the coordinate stays put).
        """
        c = self._c
        m, u = self._s1, self._s2
        g = grad
        if c["weight_decay"] != 0:
            g = g + c["weight_decay"] * self._mask * params
        mi = c["beta1"] * m + c["one_minus_beta1"] * g
        mi[np.abs(mi) < c["tiny"]] = 0
        a = np.abs(g)
        if self._eps_placement == "inside_max":
            a = a + c["eps"]
        ui = np.maximum(c["beta2"] * u, a)
        ui[ui < c["tiny"]] = 0
        m[...] = mi
        u[...] = ui
        moving = ui > 0
        step = np.zeros_like(params)
        np.divide(lr_t * mi, ui, out=step, where=moving)
        params -= step
        if average is not None:
            t = self._dtype.type
            average[...] = t(tau) * params + t(1.0 - tau) * average


class Adam(Optimizer):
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

    def step_unchecked(
        self, params: np.ndarray, grad: np.ndarray, average: np.ndarray | None, tau: float
    ) -> None:
        """:meth:`Optimizer.step` with its inputs already validated (no checks)."""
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
