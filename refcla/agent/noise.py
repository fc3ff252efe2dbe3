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

Parameters (:class:`~refcla.agent.config.NoiseConfig`, the one source of their defaults):
:math:`\theta = 0.15`, :math:`\sigma = 0.2` (original DDPG, Lillicrap et al. 2016),
:math:`\Delta t = 1` and :math:`\mu = 0`. With :math:`\Delta t = 1` the step is the common form
:math:`x + \theta(\mu - x) + \sigma n` (correlation time about 6 steps, stationary deviation
about 0.38, reached within a few steps). Neither the paper nor original DDPG states
:math:`\Delta t`; :math:`10^{-2}`, the value of the DDPG-era reference implementations of this
noise (OpenAI Baselines, keras-rl), gives a slowly varying drift instead: correlation time
:math:`1/(\theta\Delta t) \approx 667` steps, stationary standard deviation
:math:`\sigma\sqrt{\Delta t / (1 - (1-\theta\Delta t)^2)} \approx 0.37`, reached gradually
from :math:`x_0 = 0` (about :math:`0.2\sqrt{k/100}` after :math:`k \ll 667` steps), which
starves the exploration of the short early episodes (decision D18).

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
import warnings
from typing import Any

import numpy as np

from refcla.agent.config import NoiseConfig, resolve
from refcla.checks import check_dtype, check_int, check_rng

__all__ = ["OrnsteinUhlenbeck"]

#: The keywords of the 0.1 constructor and the NoiseConfig fields they became.
_OLD_KEYWORDS = {"theta": "ou_theta", "sigma": "ou_sigma", "dt": "ou_dt"}


def _noise_config(config: NoiseConfig | None, options: dict[str, Any]) -> NoiseConfig:
    """``config``, or a :class:`NoiseConfig` from the keyword ``options`` (its field names,
    or the deprecated ``theta``/``sigma``/``dt``)."""
    old = [key for key in options if key in _OLD_KEYWORDS]
    if old:
        warnings.warn(
            f"OrnsteinUhlenbeck({'=, '.join(old)}=) is deprecated; use "
            f"{'=, '.join(_OLD_KEYWORDS[k] for k in old)}= or config=NoiseConfig(...)",
            DeprecationWarning,
            stacklevel=3,
        )
    fields = {_OLD_KEYWORDS.get(key, key): value for key, value in options.items()}
    return resolve(NoiseConfig, config, fields, "OrnsteinUhlenbeck")


class OrnsteinUhlenbeck:
    """Ornstein–Uhlenbeck process of dimension ``size`` (see the module docstring).

    Parameters
    ----------
    size
        Dimension (the action width).
    config
        The :class:`~refcla.agent.config.NoiseConfig`: ``ou_theta`` (mean reversion
        :math:`\\theta \\ge 0`, default 0.15), ``ou_sigma`` (scale :math:`\\sigma \\ge 0`,
        default 0.2) and ``ou_dt`` (time step :math:`\\Delta t > 0`, default 1). Its fields may
        instead be given as keywords (not both). The 0.1 keywords ``theta``, ``sigma``, ``dt``
        still work for one release, with a ``DeprecationWarning``.
    mu
        Mean :math:`\\mu` (scalar or ``size`` values; default 0).
    dtype
        ``float64`` (default) or ``float32`` for the state and the output.
    """

    def __init__(
        self,
        size: int,
        config: NoiseConfig | None = None,
        *,
        mu: float | np.ndarray = 0.0,
        dtype: type | np.dtype = np.float64,
        **options: Any,
    ) -> None:
        size = check_int(size, "size", 1)
        config = _noise_config(config, options)
        self.config = config
        self.theta = float(config.ou_theta)
        self.sigma = float(config.ou_sigma)
        self.dt = float(config.ou_dt)
        dt_ = np.dtype(check_dtype(dtype))
        m = np.asarray(mu, dtype=np.float64)
        if m.ndim == 0:
            m = np.full(size, float(m))
        if m.shape != (size,) or not np.all(np.isfinite(m)):
            raise ValueError(f"mu must be a finite scalar or {size} values, got {mu!r}")
        self.size = size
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
        check_rng(rng)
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
