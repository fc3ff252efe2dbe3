r"""The caller-owned, reused mini-batch of the replay fast path (``SampleBuffer``).

``PrioritizedReplay.sample(K, rng, β)`` returns a fresh ``Batch`` on every call (eight new
arrays; a batch never aliases another). A training loop that consumes each batch before
it draws the next does not need that guarantee, and pays for it on every step. The fast
path gives it up explicitly:

.. code-block:: python

    out = buf.sample_buffer(64)               # once: preallocated arrays
    for step in ...:
        batch = buf.sample_into(out, rng, beta)   # Alg. 1 l. 14-15, one compiled call
        td = agent.update(batch, batch.weights)
        buf.update_priorities(batch.indices, td)  # Alg. 1 l. 16-17

``sample_into`` draws the K uniforms with ``rng.random(out=out.uniforms)``, which takes
exactly the draws ``rng.random(K)`` takes (the same values, the same generator state
afterwards), then runs ``sample``'s own kernel (``replay_sample``) on them into the
preallocated arrays. The batch is therefore bit-identical to ``sample(K, rng, β)`` from
the same generator state. ``sample_into_from_uniforms(out, β)`` uses the uniforms the
caller wrote into ``out.uniforms`` (the analogue of ``sample_from_uniforms``).

Every call overwrites the same arrays: ``out.batch`` (the ``Batch`` both methods
return) is valid until the next call with ``out``. Copy what must outlive it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from refcla.checks import check_dtype, check_int

if TYPE_CHECKING:
    from refcla.replay.per import Batch

__all__ = ["SampleBuffer"]


class SampleBuffer:
    """Preallocated output of ``PrioritizedReplay.sample_into`` for ``batch_size`` samples.

    Build it with ``PrioritizedReplay.sample_buffer(batch_size)`` (or directly, with the
    buffer's ``obs_dim``, ``act_dim`` and ``dtype``). ``uniforms`` (K,) float64 is the
    caller-owned draw buffer; ``batch`` the reused ``Batch`` its arrays back.
    """

    __slots__ = ("_batch_size", "_spec", "_uniforms", "_batch", "_arrays")

    def __init__(
        self, batch_size: int, obs_dim: int, act_dim: int, dtype: type | np.dtype = np.float64
    ) -> None:
        from refcla.replay.per import Batch  # per imports this module

        K = check_int(batch_size, "batch_size", 1)
        o = check_int(obs_dim, "obs_dim", 1)
        a = check_int(act_dim, "act_dim", 1)
        dt = np.dtype(check_dtype(dtype))
        self._batch_size = K
        self._spec = (o, a, dt.char)
        self._uniforms = np.zeros(K, dtype=np.float64)
        z = np.zeros
        self._arrays = (
            z(K, np.int64),  # indices
            z(K, dt),  # weights
            z(K, np.float64),  # probabilities
            z((K, o), dt),  # obs
            z((K, a), dt),  # act
            z(K, dt),  # rew
            z((K, o), dt),  # next_obs
            z(K, np.bool_),  # done
        )
        idx, w, prob, obs, act, rew, nxt, done = self._arrays
        self._batch = Batch(idx, w, obs, act, rew, nxt, done, prob)

    # Read-only: the kernel writes K entries into these very arrays, so none of them
    # may be replaced by one of another length.
    @property
    def batch_size(self) -> int:
        """K, the number of samples per call."""
        return self._batch_size

    @property
    def spec(self) -> tuple[int, int, str]:
        """(obs_dim, act_dim, dtype character): what ``sample_into`` compares."""
        return self._spec

    @property
    def uniforms(self) -> np.ndarray:
        """The (K,) float64 draw buffer (write into it, do not replace it)."""
        return self._uniforms

    @property
    def batch(self) -> Batch:
        """The reused ``Batch`` over the arrays, which every call overwrites."""
        return self._batch

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """The kernel's outputs in ``replay_sample``'s order: indices, weights,
        probabilities, obs, act, rew, next_obs, done."""
        return self._arrays

    def __repr__(self) -> str:
        o, a, char = self.spec
        return (
            f"SampleBuffer(batch_size={self.batch_size}, obs_dim={o}, act_dim={a}, "
            f"dtype={np.dtype(char).name})"
        )
