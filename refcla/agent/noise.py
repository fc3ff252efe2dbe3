r"""Ornstein–Uhlenbeck exploration noise (Alg. 1 l. 6, 9).

The Ornstein–Uhlenbeck process :math:`dx = \theta(\mu - x)\,dt + \sigma\,dW` is discretised
with the Euler–Maruyama scheme, one step per environment step:

.. math::

    x_{k+1} = x_k + \theta(\mu - x_k)\,\Delta t + \sigma\sqrt{\Delta t}\; n_k,
    \qquad n_k \sim \mathcal{N}(0, I),

evaluated element-wise in exactly this order, ``x + theta * (mu - x) * dt +
(sigma * sqrt(dt)) * n``, with :math:`\sigma\sqrt{\Delta t}` computed once in float64.
:math:`x_0 = \mu` after :meth:`OrnsteinUhlenbeck.reset` (Alg. 1 l. 6: a new random process
per episode).

Parameters: :math:`\theta = 0.15`, :math:`\sigma = 0.2` (original DDPG, Lillicrap et al. 2016),
:math:`\mu = 0` and :math:`\Delta t = 10^{-2}`. Neither the paper nor original DDPG states
:math:`\Delta t`; :math:`10^{-2}` is the value of the widely used DDPG-era reference
implementations of this noise (OpenAI Baselines, keras-rl). With it the process is a slowly
varying drift: correlation time :math:`1/(\theta\Delta t) \approx 667` steps, stationary
standard deviation :math:`\sigma\sqrt{\Delta t / (1 - (1-\theta\Delta t)^2)} \approx 0.37`,
reached gradually from :math:`x_0 = 0` (about :math:`0.2\sqrt{k/100}` after :math:`k \ll 667`
steps). ``dt=1`` gives the other common form :math:`x + \theta(\mu - x) + \sigma n`
(correlation time about 6 steps, stationary deviation about 0.38, reached within a few
steps); the training loop uses it by default (``TrainConfig.ou_dt``), because with
:math:`\Delta t = 10^{-2}` the noise of the short early episodes stays far below its
stationary size.

Units: the noise is in units of the normalised action, the tanh output of the actor before
the scaling by the action bound. The training loop adds ``bound * x`` to ``DDPG.act(obs)``
and clips to ``[-bound, bound]``, so that the same :math:`\sigma` explores the same fraction
of the action range in every task.

Randomness is an input: :meth:`OrnsteinUhlenbeck.step` takes the standard normal draws
:math:`n_k`; :meth:`OrnsteinUhlenbeck.sample` draws them from a ``numpy.random.Generator``
(``rng.standard_normal(size)``) and calls :meth:`~OrnsteinUhlenbeck.step`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["OrnsteinUhlenbeck"]


def _real(value: object, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonneg and not v >= 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


class OrnsteinUhlenbeck:
    """Ornstein–Uhlenbeck process of dimension ``size`` (see the module docstring).

    Parameters
    ----------
    size
        Dimension (the action width).
    theta
        Mean-reversion rate :math:`\\theta \\ge 0` (default 0.15).
    sigma
        Scale :math:`\\sigma \\ge 0` (default 0.2).
    dt
        Time step :math:`\\Delta t > 0` (default ``1e-2``).
    mu
        Mean :math:`\\mu` (scalar or ``size`` values; default 0).
    dtype
        ``float64`` (default) or ``float32`` for the state and the output.
    """

    def __init__(
        self,
        size: int,
        theta: float = 0.15,
        sigma: float = 0.2,
        dt: float = 1e-2,
        mu: float | np.ndarray = 0.0,
        *,
        dtype: type | np.dtype = np.float64,
    ) -> None:
        if isinstance(size, bool) or not isinstance(size, int | np.integer):
            raise TypeError(f"size must be an int, got {type(size).__name__}")
        if size < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self.theta = _real(theta, "theta", nonneg=True)
        self.sigma = _real(sigma, "sigma", nonneg=True)
        self.dt = _real(dt, "dt", positive=True)
        dt_ = np.dtype(dtype)
        if dt_ not in (np.dtype(np.float64), np.dtype(np.float32)):
            raise ValueError(f"dtype must be float64 or float32, got {dt_}")
        m = np.asarray(mu, dtype=np.float64)
        if m.ndim == 0:
            m = np.full(int(size), float(m))
        if m.shape != (size,) or not np.all(np.isfinite(m)):
            raise ValueError(f"mu must be a finite scalar or {size} values, got {mu!r}")
        self.size = int(size)
        self.dtype = dt_
        self.mu = m.astype(dt_)
        self._scale = self.sigma * math.sqrt(self.dt)  # sigma * sqrt(dt), in float64
        self._x = self.mu.copy()

    @property
    def state(self) -> np.ndarray:
        """The current value :math:`x_k` (copy)."""
        return self._x.copy()

    def reset(self) -> None:
        """Restart the process at :math:`x_0 = \\mu` (Alg. 1 l. 6)."""
        self._x[...] = self.mu

    def step(self, normals: np.ndarray) -> np.ndarray:
        """Advance one step with the standard normal draws ``normals`` (shape ``(size,)``)
        and return the new :math:`x_{k+1}` (a copy)."""
        n = np.asarray(normals)
        if n.shape != (self.size,):
            raise ValueError(f"normals must have shape ({self.size},), got {n.shape}")
        if n.dtype.kind not in "fiu" or not np.all(np.isfinite(n)):
            raise ValueError("normals must be finite real numbers")
        n = n.astype(self.dtype, copy=False)
        x = self._x
        t = self.dtype.type
        self._x = x + t(self.theta) * (self.mu - x) * t(self.dt) + t(self._scale) * n
        return self._x.copy()

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """Draw ``rng.standard_normal(size)`` and :meth:`step` with it."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        return self.step(rng.standard_normal(self.size))

    def state_dict(self) -> dict[str, object]:
        """The current value ``x`` (a copy) and the parameters, for checkpoints.

        ``x`` and ``mu`` are arrays; ``theta``, ``sigma``, ``dt`` and ``dtype`` are plain
        JSON values, so the state needs no pickle.
        """
        return {
            "x": self._x.copy(),
            "mu": self.mu.copy(),
            "theta": self.theta,
            "sigma": self.sigma,
            "dt": self.dt,
            "dtype": self.dtype.name,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore :meth:`state_dict` (validated first; on error nothing changes).

        ``x`` is required; the parameters, when present, must equal this process's.
        """
        if not isinstance(state, dict):
            raise ValueError(f"state must be a dict, got {type(state).__name__}")
        x = np.asarray(state["x"]) if "x" in state else None
        if x is None or x.shape != (self.size,) or x.dtype != self.dtype:
            raise ValueError(f"state['x'] must be {self.dtype} of shape ({self.size},)")
        if not np.all(np.isfinite(x)):
            raise ValueError("state['x'] must be finite")
        for name in ("theta", "sigma", "dt", "dtype"):
            mine = self.dtype.name if name == "dtype" else getattr(self, name)
            if name in state and (type(state[name]) is not type(mine) or state[name] != mine):
                raise ValueError(f"state[{name!r}] is {state[name]!r}, this process has {mine!r}")
        if "mu" in state:
            mu = state["mu"]
            if not (isinstance(mu, np.ndarray) and mu.dtype == self.dtype) or not np.array_equal(
                mu, self.mu
            ):
                raise ValueError("state['mu'] differs from this process's mu")
        self._x = x.copy()

    def __repr__(self) -> str:
        return (
            f"OrnsteinUhlenbeck(size={self.size}, theta={self.theta}, sigma={self.sigma}, "
            f"dt={self.dt})"
        )
