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
afterwards), then runs the packed kernel ``replay_sample_into`` (nine arguments instead
of nineteen) on them. The batch is therefore bit-identical to ``sample(K, rng, β)`` from
the same generator state. ``sample_into_from_uniforms(out, β)`` uses the uniforms the
caller wrote into ``out.uniforms`` (the analogue of ``sample_from_uniforms``).

Every call overwrites the same arrays: ``out.batch`` (the ``Batch`` both methods
return) is valid until the next call with ``out``. Copy what must outlive it.

Layout: ``out.uniforms`` and ``out.batch.probabilities`` are the two halves of one float64
``work`` array; ``obs``, ``next_obs``, ``act``, ``rew`` and ``weights`` are C-contiguous
views of one flat block of the buffer's dtype (``refcla.replay.per_kernels.record_views``
followed by the K weights); ``indices`` (int64) and ``done`` (bool) are arrays of their own.
"""

from __future__ import annotations

import numpy as np

from refcla.checks import check_dtype, check_int

__all__ = ["SampleBuffer"]


class SampleBuffer:
    """Preallocated output of ``PrioritizedReplay.sample_into`` for ``batch_size`` samples.

    Build it with ``PrioritizedReplay.sample_buffer(batch_size)`` (or directly, with the
    buffer's ``obs_dim``, ``act_dim`` and ``dtype``). ``uniforms`` (K,) float64 is the
    caller-owned draw buffer; ``batch`` the reused ``Batch`` its arrays back.
    """

    __slots__ = ("batch_size", "spec", "uniforms", "batch", "_work", "_out", "_idx", "_done")

    def __init__(
        self, batch_size: int, obs_dim: int, act_dim: int, dtype: type | np.dtype = np.float64
    ) -> None:
        from refcla.replay.per import Batch  # per imports this module

        K = check_int(batch_size, "batch_size", 1)
        o = check_int(obs_dim, "obs_dim", 1)
        a = check_int(act_dim, "act_dim", 1)
        dt = np.dtype(check_dtype(dtype))
        self.batch_size = K
        #: (obs_dim, act_dim, dtype character): what ``sample_into`` compares.
        self.spec = (o, a, dt.char)
        self._work = np.zeros(2 * K, dtype=np.float64)
        self._out = np.zeros(K * (2 * o + a + 2), dtype=dt)
        self._idx = np.zeros(K, dtype=np.int64)
        self._done = np.zeros(K, dtype=np.bool_)
        self.uniforms = self._work[:K]
        out = self._out
        n_obs = K * o
        c = 2 * n_obs + K * a
        self.batch = Batch(
            self._idx,
            out[c + K : c + 2 * K],
            out[:n_obs].reshape(K, o),
            out[2 * n_obs : c].reshape(K, a),
            out[c : c + K],
            out[n_obs : 2 * n_obs].reshape(K, o),
            self._done,
            self._work[K:],
        )

    def __repr__(self) -> str:
        o, a, char = self.spec
        return (
            f"SampleBuffer(batch_size={self.batch_size}, obs_dim={o}, act_dim={a}, "
            f"dtype={np.dtype(char).name})"
        )
