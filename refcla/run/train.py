r"""Algorithm 1: DDPG with prioritized experience replay and the classification scheme.

One loop serves every replay scheme (``uniform``, ``per``, ``per+cla``, ``per+smallest``).
Read top to bottom, one environment step of ``Trainer._run_episode`` is Alg. 1 l. 9–23:

.. code-block:: text

    a_t = μ(s_t) + N_t                      Alg. 1 l. 9   (uniform random during warm-up)
    r_t, s_{t+1} = env.step(a_t)            Alg. 1 l. 10
    D[κ] ← (s_t, a_t, r_t, s_{t+1}), p_t = max_{i<t} p_i      Alg. 1 l. 11
    GenerateSegmentation if κ == N − 1      Alg. 1 l. 12  (per+cla only)
    sample K with P(i) = p_i^α / Σ p^α      Alg. 1 l. 14
    w_i, δ_i; critic and actor steps        Alg. 1 l. 15, 19–20
    p_i ← |δ_i| + ε; ClassificationSwap     Alg. 1 l. 16–17
    soft target updates                     Alg. 1 l. 21–23

The action rule, with :math:`\bar a` the action bound and :math:`x_t` the
Ornstein–Uhlenbeck state (Δt = 1 by default, decision T3):

.. math::  a_t = \operatorname{clip}\big(\mu(s_t) + \bar a\, x_t,\ -\bar a,\ \bar a\big),
           \qquad x_{t+1} = x_t - \theta x_t \Delta t + \sigma \sqrt{\Delta t}\, n_t,

uniform in :math:`\pm\bar a` for the first ``warmup`` steps and without noise from
``explore_until`` on (``Trainer._run_episode``). Each mini-batch uses
:math:`\beta_n = \min(1, \beta_0 + n\,\Delta\beta)` (``BetaSchedule.step`` in
``Trainer._update``). The task counts as solved at the first step where the trailing
100-episode average reaches the threshold :math:`R^*` (950 IP, 9100 IDP):

.. math::  \tfrac{1}{100}\textstyle\sum_{e=E-99}^{E} R_e \ge R^* \qquad (\texttt{Trainer.summary}).

The TD target bootstraps through time-limit truncations and not through terminations:
:math:`y = r + \gamma (1 - d)\, Q'(s', \mu'(s'))` with :math:`d = 1` only when the task
terminated (dm_env discount 0), so the 1000-step limit does not look like a failure
(``bootstrap_truncation=False`` stores a truncation as terminal instead).

Randomness is an input: a single seed feeds a :class:`numpy.random.SeedSequence`
whose children drive, each on its own stream, the training environment, the evaluation
environment, the network initialisation, the exploration noise, the replay sampling and
the warm-up actions. Checkpoints are taken at episode boundaries and hold every stream's
state, so a resumed run continues bit for bit.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from refcla import __version__, envs
from refcla.agent import DDPG, OrnsteinUhlenbeck
from refcla.envs import flat_observation
from refcla.provenance import run_provenance
from refcla.replay import BetaSchedule, SegmentedReplay, make_replay, memory
from refcla.run.checkpoint import (
    TRAIN_STATE_FORMAT,
    CheckpointError,
    env_random_state,
    load_checkpoint,
    read_train_state,
    save_checkpoint,
    set_env_random_state,
)
from refcla.run.config import TrainConfig
from refcla.run.logs import CsvLogs, Log
from refcla.threads import blas_threads

__all__ = [
    "CheckpointError",
    "CHECKPOINT_NAME",
    "DivergenceError",
    "PROVENANCE_NAME",
    "RUN_FILES",
    "TrainConfig",
    "Trainer",
    "check_memory",
    "load_checkpoint",
    "record_provenance",
    "replay_bytes",
    "save_checkpoint",
    "train",
]

#: File name of a run folder's checkpoint (the sweep runner resumes from it too).
CHECKPOINT_NAME = "checkpoint.npz"

#: File name of a run folder's provenance: the versions and platform of each start or
#: resume (decision VA9).
PROVENANCE_NAME = "provenance.json"

#: Files a run writes into its folder (``--overwrite`` removes exactly these; decision CK4).
RUN_FILES = (
    "config.json",
    "episodes.csv",
    "eval.csv",
    "lifetimes.npz",
    "summary.json",
    PROVENANCE_NAME,
    PROVENANCE_NAME + ".tmp",
    CHECKPOINT_NAME,
    CHECKPOINT_NAME + ".tmp",
    "checkpoint.pkl",  # refcla 0.1
    "checkpoint.pkl.tmp",
    "diverged.txt",
    "error.txt",  # written by the sweep runner
)


def replay_bytes(config: TrainConfig) -> int:
    """Bytes the run's replay buffer allocates up front (storage, trees, lifetimes, CLA).

    The replay layer's ``memory.allocated_bytes`` for the task's shapes, the capacity, S, φ
    and the dtype; nothing is allocated.
    """
    spec = envs.TASKS[config.task]
    r = config.replay
    sizes = memory.allocated_bytes(
        config.scheme,
        config.resolved_capacity(),
        spec.obs_dim,
        spec.act_dim,
        n_segments=r.n_segments,
        phi=r.phi,
        dtype=config.dtype,
        weight_norm=r.weight_norm,
    )
    return sizes["nbytes"] + sizes["lifetime_nbytes"]


def _available_memory() -> int | None:
    """MemAvailable from /proc/meminfo (Linux), else the physical memory, else None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(config: TrainConfig) -> None:
    """Raise ``ValueError`` naming ``capacity`` when the buffer cannot fit in memory.

    Compares :func:`replay_bytes` with the memory available now (decision CK8); the check
    is skipped where that cannot be read.
    """
    need = replay_bytes(config)
    have = _available_memory()
    if have is not None and need > have:
        raise ValueError(
            f"capacity {config.resolved_capacity()} needs {_gib(need)} of replay memory, "
            f"more than the {_gib(have)} available"
        )


def record_provenance(out_dir: Path, step: int) -> None:
    """Append this process's versions and platform to ``out_dir/provenance.json``.

    One record per start (``from_step`` 0, which replaces the records of an earlier
    attempt) or resume (``from_step`` the step the run continues from) of a run, so a run
    that was trained on two machines names both (decision VA9). Written to a temporary
    file and renamed into place; an unreadable file of an earlier attempt starts a new list.
    """
    path = out_dir / PROVENANCE_NAME
    starts: list = []
    if step > 0:
        try:
            old = json.loads(path.read_text())
            if isinstance(old, dict) and isinstance(old.get("starts"), list):
                starts = old["starts"]
        except (OSError, ValueError):
            starts = []
    starts.append({"from_step": int(step), **run_provenance()})
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"starts": starts}, indent=2) + "\n")
    os.replace(tmp, path)


def _gib(n: int) -> str:
    return f"{n / 2**30:.3g} GiB"


class DivergenceError(FloatingPointError):
    """A loss, weight or TD error became non-finite; the message names the step."""


class Trainer:
    """Algorithm 1 as an object: build with a config, call :meth:`run`."""

    def __init__(self, config: TrainConfig) -> None:
        if not isinstance(config, TrainConfig):
            raise TypeError(f"config must be a TrainConfig, got {type(config).__name__}")
        check_memory(config)
        self.config = c = config
        self.spec = envs.TASKS[c.task]
        self.dtype = dtype = np.dtype(c.dtype).type
        seeds = np.random.SeedSequence(c.seed).spawn(6)
        env_seed, eval_seed, init_ss, noise_ss, sample_ss, warm_ss = seeds
        env_options = {"flat_observation": True}
        if "terminal_reward" in envs.TASKS[c.task].options:
            env_options["terminal_reward"] = c.terminal_reward
        self.env = envs.load(c.task, seed=_int_seed(env_seed), **env_options)
        self.eval_env = envs.load(c.task, seed=_int_seed(eval_seed), **env_options)
        # Alg. 1 l. 1–2: networks and their targets.
        self.agent = DDPG(
            self.spec.obs_dim,
            self.spec.act_dim,
            self.spec.action_bound,
            np.random.default_rng(init_ss),
            c.agent,
            dtype=dtype,
        )
        # Alg. 1 l. 3–4: the buffer D, p_1 = 1, κ = 0.
        n = c.resolved_capacity()
        obs_dim, act_dim = self.spec.obs_dim, self.spec.act_dim
        self.replay = make_replay(c.scheme, n, obs_dim, act_dim, c.replay, dtype=dtype)
        self._segmented = isinstance(self.replay, SegmentedReplay)  # per+cla: Alg. 2, 3
        self.noise = OrnsteinUhlenbeck(act_dim, c.noise)
        self.beta = BetaSchedule.from_config(c.replay)
        self.noise_rng = np.random.default_rng(noise_ss)
        self.sample_rng = np.random.default_rng(sample_ss)
        # The replay fast path's reused batch (decision FP1): filled by sample_into.
        self._batch = self.replay.sample_buffer(c.batch_size)
        self.warmup_rng = np.random.default_rng(warm_ss)
        self.t = 0  # environment steps taken
        self.episode = 0
        self.log = Log()
        self.next_eval = c.eval_every
        self.next_checkpoint = c.checkpoint_every
        self.n_updates = 0
        self.wall = 0.0
        self._stop_step: int | None = None  # stop_at_target: the step the target was met
        self._bound = float(self.spec.action_bound)
        self._limit = float(np.finfo(dtype).max)  # largest value the buffer stores

    # -- one episode ------------------------------------------------------------------
    def _run_episode(self, stop_at: int) -> tuple[float, int]:
        """Run one training episode (Alg. 1 l. 6–25); stop early at step ``stop_at``."""
        c = self.config
        bound = self._bound
        K = c.batch_size
        ts = self.env.reset()
        self.noise.reset()  # Alg. 1 l. 6
        obs = flat_observation(ts)  # Alg. 1 l. 7
        if not np.all(np.abs(obs) <= self._limit):
            raise DivergenceError(
                f"the environment returned a non-finite observation at reset, step {self.t}"
            )
        ret, length = 0.0, 0
        while True:
            exploring = (c.explore_until is None or self.t < c.explore_until) and (
                self._stop_step is None
            )
            # Alg. 1 l. 9: a_t = μ(s_t) + N_t (uniform random while warming up).
            if self.t < c.warmup:
                act = self.warmup_rng.uniform(-bound, bound, size=self.spec.act_dim)
            else:
                act = self.agent.act(obs)
                if exploring:
                    act = act + bound * self.noise.sample(self.noise_rng)
                act = np.clip(act, -bound, bound)
            # Alg. 1 l. 10: execute, observe r_t and s_{t+1}.
            ts = self.env.step(act)
            next_obs = flat_observation(ts)
            rew = float(ts.reward)
            terminated = ts.last() and (ts.discount == 0.0 or not c.bootstrap_truncation)
            # Alg. 1 l. 11: store with the maximal priority at κ.
            try:
                self.replay.add(obs, act, rew, next_obs, terminated)
            except ValueError as exc:
                self._check_env_values(rew, next_obs, exc)
                raise
            self.t += 1
            ret += rew
            length += 1
            # Alg. 1 l. 12: GenerateSegmentation (per+cla: when the write filled N − 1).
            # Segment before this step's update: l. 12 precedes l. 13, so the boundaries
            # see the networks that produced the priorities being classified.
            if self._segmented and self.replay.segmentation_due:
                self.replay.segment(self.agent.td_errors)
            if self.t > c.warmup and self.replay.size >= K:
                self._update(exploring)
            obs = next_obs
            if ts.last() or self.t >= stop_at:
                return ret, length

    def _update(self, exploring: bool) -> None:
        """Alg. 1 l. 13–24 for one mini-batch."""
        beta = self.beta.step()
        # Alg. 1 l. 14–15: the fast path, bit-identical to sample(K, rng, beta) (FP1).
        batch = self.replay.sample_into(self._batch, self.sample_rng, beta)
        try:
            td = self.agent.update(batch, batch.weights)  # Alg. 1 l. 15, 19–23
        except FloatingPointError as exc:
            raise DivergenceError(f"non-finite values at step {self.t}: {exc}") from exc
        if exploring:
            self.replay.update_priorities(batch.indices, td)  # Alg. 1 l. 16–17
        else:  # after explore_until (paper Fig. 5): Eq. (6) without Alg. 3
            self.replay.update_priorities_no_swap(batch.indices, td)
        self.n_updates += 1

    def _check_env_values(self, rew: float, next_obs: np.ndarray, exc: Exception) -> None:
        """Turn a non-finite reward or observation from the environment into divergence."""
        step = self.t + 1
        if not abs(rew) <= self._limit:
            raise DivergenceError(
                f"the environment returned a non-finite reward ({rew!r}) at step {step}"
            ) from exc
        if not np.all(np.abs(next_obs) <= self._limit):
            raise DivergenceError(
                f"the environment returned a non-finite observation at step {step}"
            ) from exc

    def evaluate(self) -> list[float]:
        """Deterministic evaluation: ``eval_episodes`` episodes without noise.

        A non-finite reward or observation raises ``DivergenceError`` naming the step.
        """
        returns = []
        for _ in range(self.config.eval_episodes):
            ts = self.eval_env.reset()
            total = 0.0
            while not ts.last():
                obs = flat_observation(ts)
                if not np.all(np.isfinite(obs)):
                    raise DivergenceError(
                        f"the evaluation environment returned a non-finite observation "
                        f"(evaluation at step {self.t})"
                    )
                ts = self.eval_env.step(self.agent.act(obs))
                total += float(ts.reward)
            if not math.isfinite(total):
                raise DivergenceError(
                    f"the evaluation environment returned a non-finite reward "
                    f"(evaluation at step {self.t})"
                )
            returns.append(total)
        return returns

    # -- the run ----------------------------------------------------------------------
    def run(self, out: str | os.PathLike | None = None, progress: bool = False) -> dict:
        """The episode loop, Alg. 1 l. 5–26: train until ``config.steps``; return the summary.

        Episodes run until ``steps`` environment steps have been taken (the paper's episode
        count M is not a parameter); evaluations and checkpoints happen between episodes.
        Results go to ``out`` (see the module docstring) when it is given. The whole run
        holds BLAS at ``config.threads`` threads (:func:`refcla.threads.blas_threads`).
        """
        with blas_threads(self.config.threads):
            return self._run(out, progress)

    def _run(self, out: str | os.PathLike | None, progress: bool) -> dict:
        c = self.config
        out_dir = Path(out) if out is not None else None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            # This run now owns the folder: a divergence note of an earlier attempt is stale.
            (out_dir / "diverged.txt").unlink(missing_ok=True)
            record = c.to_dict()
            if c.notes():
                record["notes"] = c.notes()
            (out_dir / "config.json").write_text(json.dumps(record, indent=2) + "\n")
            record_provenance(out_dir, self.t)
        logs = CsvLogs(out_dir, self.log) if out_dir is not None else None
        bar = None
        if progress:
            bar = tqdm(total=c.steps, initial=self.t, unit="step", dynamic_ncols=True)
        start = time.perf_counter() - self.wall
        try:
            while self.t < c.steps and not self._solved_stop():
                t0 = self.t
                ret, length = self._run_episode(c.steps)
                self.episode += 1
                self.log.episodes.append((self.episode, self.t, ret, length))
                if logs is not None:
                    logs.episode(self.log.episodes[-1])
                if self.t >= self.next_eval or self.t >= c.steps:
                    r = self.evaluate()
                    self.log.evals.append((self.t, float(np.mean(r)), min(r), max(r)))
                    if c.stop_at_target and self._stop_step is None:
                        self._stop_step = self._first_target_step()
                    if logs is not None:
                        logs.evaluation(self.log.evals[-1])
                    while self.next_eval <= self.t:
                        self.next_eval += c.eval_every
                if bar is not None:
                    bar.update(self.t - t0)
                    rate = self.t / max(time.perf_counter() - start, 1e-9)
                    bar.set_postfix(ep=self.episode, ret=f"{ret:.1f}", sps=f"{rate:.0f}")
                self.wall = time.perf_counter() - start
                if out_dir is not None and c.checkpoint_every and self.t >= self.next_checkpoint:
                    while self.next_checkpoint <= self.t:
                        self.next_checkpoint += c.checkpoint_every
                    self.save(out_dir / CHECKPOINT_NAME)
        except DivergenceError as exc:
            if out_dir is not None:
                (out_dir / "diverged.txt").write_text(str(exc) + "\n")
            raise
        finally:
            if bar is not None:
                bar.close()
            if logs is not None:
                logs.close()
        self.wall = time.perf_counter() - start
        summary = self.summary()
        if out_dir is not None:
            self.write_results(out_dir, summary)
            if c.checkpoint_every:
                self.save(out_dir / CHECKPOINT_NAME)
        return summary

    def summary(self) -> dict:
        """Best 100-episode average, step solved, final evaluation, wall time, steps/s."""
        returns = np.array([e[2] for e in self.log.episodes], dtype=np.float64)
        steps = [e[1] for e in self.log.episodes]
        best, solved = None, None
        if len(returns) >= 100:
            window = np.convolve(returns, np.ones(100) / 100.0, mode="valid")
            best = float(window.max())
            if self.spec.solved_threshold is not None:
                hit = np.nonzero(window >= self.spec.solved_threshold)[0]
                solved = int(steps[hit[0] + 99]) if len(hit) else None
        target = self.spec.eval_target
        first_hit = self._first_target_step()
        return {
            "task": self.config.task,
            "scheme": self.config.scheme,
            "capacity": self.config.resolved_capacity(),
            "seed": self.config.seed,
            "steps": self.t,
            "episodes": self.episode,
            "updates": self.n_updates,
            "best_100_episode_average": best,
            "solved_step": solved,
            "eval_target": target,
            "first_eval_target_step": first_hit,
            "target_stop_step": self._stop_step,
            "final_eval_return": self.log.evals[-1][1] if self.log.evals else None,
            "best_eval_return": max((e[1] for e in self.log.evals), default=None),
            "wall_time_s": self.wall,
            "steps_per_s": self.t / self.wall if self.wall > 0 else None,
            "refcla_version": __version__,
        }

    def _solved_stop(self) -> bool:
        """``stop_when_solved``: the trailing 100-episode training average has reached the
        solved threshold and ``min_steps`` steps have run (derived from the episode log,
        so a resumed run stops where the uninterrupted one would)."""
        c = self.config
        if not c.stop_when_solved or self.t < c.min_steps or len(self.log.episodes) < 100:
            return False
        last = [e[2] for e in self.log.episodes[-100:]]
        return float(np.mean(last)) >= self.spec.solved_threshold

    def _first_target_step(self) -> int | None:
        """Step of the first evaluation whose mean return reached the task's target."""
        target = self.spec.eval_target
        if target is None:
            return None
        return next((e[0] for e in self.log.evals if e[1] >= target), None)

    def write_results(self, out_dir: Path, summary: dict) -> None:
        """Write lifetimes.npz and summary.json (the CSV logs are written as the run goes)."""
        np.savez_compressed(out_dir / "lifetimes.npz", **self.lifetime_arrays())
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    def lifetime_arrays(self) -> dict:
        """Arrays for Figs. 4–5: lifetimes at overwrite and the frozen-boundary records."""
        arrays: dict = {}
        tracker = self.replay.lifetime
        if tracker is not None:
            arrays.update(
                lifetime=tracker.lifetimes(),
                birth=tracker.births(),
                overwrite_step=tracker.overwrite_steps(),
                swaps=tracker.swap_counts(),
            )
        if self._segmented:
            for k, v in self.replay.boundary_records().items():
                arrays[f"boundary_{k}"] = np.asarray(v)
        return arrays

    # -- checkpoints --------------------------------------------------------------------
    def state(self) -> dict:
        """Everything needed to continue bit for bit (taken at an episode boundary).

        Plain JSON values and NumPy arrays only (decision CK1): the config, the counters,
        the logs, the agent's, buffer's, noise's and β schedule's ``state_dict``, the
        ``bit_generator.state`` of every Generator and the environments' random states.
        """
        return {
            "format": TRAIN_STATE_FORMAT,
            "refcla_version": __version__,
            "config": self.config.to_dict(),
            "t": self.t,
            "episode": self.episode,
            "n_updates": self.n_updates,
            "next_eval": self.next_eval,
            "next_checkpoint": self.next_checkpoint,
            "wall": self.wall,
            "log": {
                "episodes": [list(r) for r in self.log.episodes],
                "evals": [list(r) for r in self.log.evals],
            },
            "agent": self.agent.state_dict(),
            "replay": self.replay.state_dict(),
            "noise": self.noise.state_dict(),
            "beta": self.beta.state_dict(),
            "rngs": {name: g.bit_generator.state for name, g in self._named_rngs().items()},
            "env_random": env_random_state(self.env),
            "eval_env_random": env_random_state(self.eval_env),
        }

    def _named_rngs(self) -> dict[str, np.random.Generator]:
        return {"noise": self.noise_rng, "sample": self.sample_rng, "warmup": self.warmup_rng}

    def save(self, path: str | os.PathLike) -> None:
        """Write a checkpoint atomically (:func:`save_checkpoint`)."""
        save_checkpoint(path, self.state())

    @classmethod
    def resume(cls, path: str | os.PathLike, steps: int | None = None) -> Trainer:
        """Rebuild a trainer from a checkpoint written by :meth:`save`.

        ``steps``, when given, replaces the run's ``config.steps`` (to extend it); it must
        be at least the steps already taken. Any problem with the file, including a
        missing or ill-typed entry, raises ``CheckpointError`` naming the file and the
        entry; nothing in the file is ever executed.
        """
        path = Path(path)
        return cls.from_state(load_checkpoint(path), path, steps=steps)

    @classmethod
    def from_state(
        cls, state: dict, path: str | os.PathLike = "<state>", steps: int | None = None
    ) -> Trainer:
        """Rebuild a trainer from :meth:`state` (as :func:`load_checkpoint` returns it).

        ``path`` names the source in error messages; ``steps`` as for :meth:`resume`.
        """
        path = Path(path)
        st = read_train_state(state, path, steps)
        trainer = cls(st.config)
        try:
            trainer.agent.load_state_dict(st.sections["agent"])
            trainer.replay.load_state_dict(st.sections["replay"])
            trainer.noise.load_state_dict(st.sections["noise"])
            trainer.beta.load_state_dict(st.sections["beta"])
            rng_states = st.sections["rngs"]
            for name, g in trainer._named_rngs().items():
                if name not in rng_states:
                    raise ValueError(f"rngs is missing {name!r}")
                g.bit_generator.state = rng_states[name]
            set_env_random_state(trainer.env, st.env_random)
            set_env_random_state(trainer.eval_env, st.eval_env_random)
        except (TypeError, ValueError, KeyError) as exc:
            raise CheckpointError(f"{path}: {exc}") from exc
        for name, value in st.counters.items():
            setattr(trainer, name, value)
        trainer.wall = st.wall
        trainer.log = Log(st.episodes, st.evals)
        if st.config.stop_at_target:  # derived from the evaluations, not stored
            trainer._stop_step = trainer._first_target_step()
        return trainer


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def train(config: TrainConfig, out: str | os.PathLike | None = None, progress: bool = False):
    """Run Algorithm 1 with ``config``; results go to ``out`` (see :meth:`Trainer.run`)."""
    return Trainer(config).run(out, progress=progress)
