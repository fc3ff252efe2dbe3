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
terminated (dm_env discount 0), so the 1000-step limit does not look like a failure.

Randomness is an input: a single seed feeds a :class:`numpy.random.SeedSequence`
whose children drive, each on its own stream, the training environment, the evaluation
environment, the network initialisation, the exploration noise, the replay sampling and
the warm-up actions. Checkpoints are taken at episode boundaries and hold every stream's
state, so a resumed run continues bit for bit.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import os
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from refcla import __version__

__all__ = [
    "CheckpointError",
    "CHECKPOINT_NAME",
    "DivergenceError",
    "TrainConfig",
    "Trainer",
    "load_checkpoint",
    "save_checkpoint",
    "train",
]


@dataclass
class TrainConfig:
    """Every hyper-parameter of a training run (defaults: the paper's Sec. III-A)."""

    task: str = "inverted_pendulum"
    """Task name, see ``refcla.envs.TASKS``."""
    scheme: str = "per+cla"
    """Replay scheme: ``uniform``, ``per``, ``per+cla`` or ``per+smallest``."""
    capacity: int | None = None
    """Replay buffer size N (M for PER); ``None`` takes the task's default."""
    steps: int = 50_000
    """Environment steps to run (training steps, evaluation excluded)."""
    seed: int = 0
    """Root seed of every random stream."""
    warmup: int = 1_000
    """Steps of uniform random actions before the first update (Alg. 1 'warms up')."""
    batch_size: int = 64
    """Mini-batch size K."""
    gamma: float = 0.99
    """Discount factor γ."""
    tau: float = 1e-2
    """Soft target update rate τ (Alg. 1 l. 21–23)."""
    actor_lr: float = 1e-4
    """Actor learning rate."""
    critic_lr: float = 1e-3
    """Critic learning rate."""
    hidden: tuple[int, int] = (400, 300)
    """Hidden layer widths of actor and critic."""
    action_layer: int = 1
    """Critic layer the action enters at: 1 = second layer (original DDPG), 0 = input."""
    critic_weight_decay: float = 0.0
    """L2 weight decay of the critic (original DDPG used 1e-2; the paper does not say)."""
    optimizer: str = "adamax"
    """``adamax`` (the paper) or ``adam``."""
    alpha: float = 0.6
    """PER prioritisation exponent α (Eq. (7))."""
    beta0: float = 0.4
    """Initial IS exponent β (Eq. (8))."""
    beta_increment: float = 6.666e-6
    """β increment per mini-batch, capped at 1."""
    epsilon: float = 1e-6
    """ε in p = |δ| + ε (Eq. (6))."""
    weight_norm: str = "batch"
    """IS weight normalisation: ``batch`` max or ``global`` max (min tree)."""
    n_segments: int = 16
    """Number of segments S (Eq. (9))."""
    tanh_c: float | None = None
    """C of Eq. (9); ``None`` takes ``refcla.cla``'s default."""
    phi: float = 1.0
    """Fraction φ of the buffer re-evaluated at each segmentation."""
    frozen_fraction: float = 0.2
    """Frozen region length as a fraction f of N (Alg. 3)."""
    ou_theta: float = 0.15
    """Ornstein–Uhlenbeck mean reversion θ."""
    ou_sigma: float = 0.2
    """Ornstein–Uhlenbeck scale σ."""
    ou_dt: float | None = 1.0
    """Ornstein–Uhlenbeck time step (1: x ← x + θ(μ−x) + σ·n); ``None``: ``refcla.noise``'s."""
    explore_until: int | None = None
    """Stop exploration noise and CLA swaps from this step on (paper Fig. 5); ``None``: never."""
    eval_every: int = 2_500
    """Run deterministic evaluation episodes every this many steps (at episode ends)."""
    eval_episodes: int = 3
    """Deterministic evaluation episodes per evaluation."""
    checkpoint_every: int = 10_000
    """Write a checkpoint every this many steps (at episode ends); 0 disables."""
    dtype: str = "float64"
    """Network and storage precision: ``float64`` or ``float32``."""
    terminal_reward: bool = True
    """Pay the reward on the terminating step (Gym v2/v4 semantics)."""

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first invalid field."""
        from refcla import envs
        from refcla.schemes import SCHEMES

        if self.task not in envs.TASKS:
            raise ValueError(f"task must be one of {sorted(envs.TASKS)}, got {self.task!r}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {list(SCHEMES)}, got {self.scheme!r}")
        positive = ("steps", "batch_size", "eval_episodes", "eval_every")
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.capacity is not None and self.capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {self.capacity!r}")
        if self.warmup < 0 or self.checkpoint_every < 0:
            raise ValueError("warmup and checkpoint_every must be >= 0")
        if self.dtype not in ("float64", "float32"):
            raise ValueError(f"dtype must be 'float64' or 'float32', got {self.dtype!r}")
        if not 0.0 < self.phi <= 1.0:
            raise ValueError(f"phi must be in (0, 1], got {self.phi!r}")
        if not 0.0 <= self.frozen_fraction <= 1.0:
            raise ValueError(f"frozen_fraction must be in [0, 1], got {self.frozen_fraction!r}")

    def resolved_capacity(self) -> int:
        """The buffer size N this run uses."""
        if self.capacity is not None:
            return int(self.capacity)
        return DEFAULT_CAPACITY.get(self.task, 10_000)

    def to_dict(self) -> dict:
        """A JSON-ready dict of every field."""
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown TrainConfig fields: {sorted(unknown)}")
        d = dict(d)
        if "hidden" in d:
            d["hidden"] = tuple(int(h) for h in d["hidden"])
        return cls(**d)


_PENDULUM_TASKS = ("inverted_pendulum", "inverted_double_pendulum")

#: File name of a run folder's checkpoint (the sweep runner resumes from it too).
CHECKPOINT_NAME = "checkpoint.pkl"

#: Default buffer size per task when ``capacity`` is not given.
DEFAULT_CAPACITY = {"inverted_pendulum": 1_000, "inverted_double_pendulum": 669}

#: Deterministic evaluation return that counts as reaching the task (issue acceptance):
#: the maximum 1000 on the inverted pendulum, the solved threshold 9100 on the double.
EVAL_TARGET = {"inverted_pendulum": 1000.0, "inverted_double_pendulum": 9100.0}


class DivergenceError(FloatingPointError):
    """A loss, weight or TD error became non-finite; the message names the step."""


class CheckpointError(ValueError):
    """A checkpoint file is truncated, corrupted, foreign or from another config."""


_MAGIC = b"REFCLA-CHECKPOINT-1\n"


def save_checkpoint(path: str | os.PathLike, payload: dict) -> None:
    """Write ``payload`` atomically (temp file, fsync, rename) with a sha256 trailer."""
    path = Path(path)
    body = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    digest = hashlib.sha256(body).digest()
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(_MAGIC)
        fh.write(len(body).to_bytes(8, "little"))
        fh.write(body)
        fh.write(digest)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Read a checkpoint written by :func:`save_checkpoint`, checking magic, length and hash."""
    path = Path(path)
    data = path.read_bytes()
    if not data.startswith(_MAGIC):
        raise CheckpointError(f"{path} is not a refcla checkpoint (bad magic)")
    off = len(_MAGIC)
    if len(data) < off + 8 + 32:
        raise CheckpointError(f"{path} is truncated")
    n = int.from_bytes(data[off : off + 8], "little")
    body = data[off + 8 : off + 8 + n]
    digest = data[off + 8 + n :]
    if len(body) != n or len(digest) != 32:
        raise CheckpointError(f"{path} is truncated ({len(data)} bytes)")
    if hashlib.sha256(body).digest() != digest:
        raise CheckpointError(f"{path} is corrupted (sha256 mismatch)")
    try:
        return pickle.loads(body)
    except (AttributeError, ImportError, ModuleNotFoundError, pickle.UnpicklingError) as exc:
        raise CheckpointError(
            f"{path} was written by an incompatible refcla version ({exc})"
        ) from exc


@dataclass
class _Log:
    episodes: list = field(default_factory=list)  # (episode, step, return, length)
    evals: list = field(default_factory=list)  # (step, mean, min, max)
    fig4: list = field(default_factory=list)


class _CsvLogs:
    """episodes.csv and eval.csv, written row by row so a long run can be watched.

    On resume the files are rewritten from the checkpoint's log first, so they never
    hold rows from after the checkpoint.
    """

    def __init__(self, out_dir: Path, log: _Log) -> None:
        self._files = []
        self._episodes = self._open(
            out_dir / "episodes.csv", ["episode", "step", "return", "length"]
        )
        self._evals = self._open(
            out_dir / "eval.csv", ["step", "mean_return", "min_return", "max_return"]
        )
        for row in log.episodes:
            self.episode(row, flush=False)
        for row in log.evals:
            self.evaluation(row, flush=False)
        self._flush()

    def _open(self, path: Path, header: list[str]):
        fh = open(path, "w", newline="")  # closed in close()
        self._files.append(fh)
        writer = csv.writer(fh)
        writer.writerow(header)
        return writer

    def _flush(self) -> None:
        for fh in self._files:
            fh.flush()

    def episode(self, row: tuple, flush: bool = True) -> None:
        ep, step, ret, length = row
        self._episodes.writerow([ep, step, repr(float(ret)), length])
        if flush:
            self._flush()

    def evaluation(self, row: tuple, flush: bool = True) -> None:
        self._evals.writerow([row[0], *(repr(float(x)) for x in row[1:])])
        if flush:
            self._flush()

    def close(self) -> None:
        for fh in self._files:
            fh.close()


class Trainer:
    """Algorithm 1 as an object: build with a config, call :meth:`run`."""

    def __init__(self, config: TrainConfig) -> None:
        from refcla import envs
        from refcla.ddpg import DDPG
        from refcla.noise import OrnsteinUhlenbeck
        from refcla.replay import BetaSchedule
        from refcla.schemes import make_replay, scheme_options

        config.validate()
        self.config = c = config
        self.spec = envs.TASKS[c.task]
        dtype = np.float64 if c.dtype == "float64" else np.float32
        self.dtype = dtype
        seeds = np.random.SeedSequence(c.seed).spawn(6)
        env_seed, eval_seed, init_ss, noise_ss, sample_ss, warm_ss = seeds
        # Alg. 1 l. 1–2: networks and their targets.
        env_options = {"flat_observation": True}
        if c.task in _PENDULUM_TASKS:
            env_options["terminal_reward"] = c.terminal_reward
        self.env = envs.load(c.task, seed=_int_seed(env_seed), **env_options)
        self.eval_env = envs.load(c.task, seed=_int_seed(eval_seed), **env_options)
        self.agent = DDPG(
            self.spec.obs_dim,
            self.spec.act_dim,
            self.spec.action_bound,
            np.random.default_rng(init_ss),
            hidden=tuple(c.hidden),
            actor_lr=c.actor_lr,
            critic_lr=c.critic_lr,
            gamma=c.gamma,
            tau=c.tau,
            critic_weight_decay=c.critic_weight_decay,
            action_layer=c.action_layer,
            optimizer=c.optimizer,
            dtype=dtype,
        )
        # Alg. 1 l. 3–4: the buffer D, p_1 = 1, κ = 0.
        options = dict(alpha=c.alpha, epsilon=c.epsilon, dtype=dtype, weight_norm=c.weight_norm)
        if c.scheme == "per+cla":
            options.update(n_segments=c.n_segments, phi=c.phi, frozen_fraction=c.frozen_fraction)
            if c.tanh_c is not None:
                options["C"] = c.tanh_c
        accepted = scheme_options(c.scheme)
        options = {k: v for k, v in options.items() if k in accepted}
        self.replay = make_replay(
            c.scheme, c.resolved_capacity(), self.spec.obs_dim, self.spec.act_dim, **options
        )
        noise_kw = dict(theta=c.ou_theta, sigma=c.ou_sigma)
        if c.ou_dt is not None:
            noise_kw["dt"] = c.ou_dt
        self.noise = OrnsteinUhlenbeck(self.spec.act_dim, **noise_kw)
        self.beta = BetaSchedule(start=c.beta0, increment=c.beta_increment, end=1.0)
        self.noise_rng = np.random.default_rng(noise_ss)
        self.sample_rng = np.random.default_rng(sample_ss)
        self.warmup_rng = np.random.default_rng(warm_ss)
        self.t = 0  # environment steps taken
        self.episode = 0
        self.log = _Log()
        self.next_eval = c.eval_every
        self.next_checkpoint = c.checkpoint_every
        self.n_updates = 0
        self.wall = 0.0
        self._bound = float(self.spec.action_bound)

    # -- one episode ------------------------------------------------------------------
    def _run_episode(self, stop_at: int) -> tuple[float, int]:
        """Run one training episode (Alg. 1 l. 6–25); stop early at step ``stop_at``."""
        from refcla.envs import flat_observation

        c = self.config
        bound = self._bound
        K = c.batch_size
        ts = self.env.reset()
        self.noise.reset()  # Alg. 1 l. 6
        obs = flat_observation(ts)  # Alg. 1 l. 7
        ret, length = 0.0, 0
        exploring = True
        while True:
            exploring = c.explore_until is None or self.t < c.explore_until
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
            terminated = ts.last() and ts.discount == 0.0
            # Alg. 1 l. 11: store with the maximal priority at κ.
            self.replay.add(obs, act, rew, next_obs, terminated)
            self.t += 1
            ret += rew
            length += 1
            # Alg. 1 l. 12: GenerateSegmentation (per+cla: when the write filled N − 1).
            # Segment before this step's update: l. 12 precedes l. 13, so the boundaries
            # see the networks that produced the priorities being classified.
            if self.replay.segmentation_due:
                self.replay.segment(self.agent.td_errors)
            if self.t > c.warmup and self.replay.size >= K:
                self._update(exploring)
            obs = next_obs
            if ts.last() or self.t >= stop_at:
                return ret, length

    def _update(self, exploring: bool) -> None:
        """Alg. 1 l. 13–24 for one mini-batch."""
        beta = self.beta.step()
        batch = self.replay.sample(self.config.batch_size, self.sample_rng, beta)  # Alg. 1 l. 14–15
        try:
            td = self.agent.update(batch, batch.weights)  # Alg. 1 l. 15, 19–23
        except FloatingPointError as exc:
            raise DivergenceError(f"non-finite values at step {self.t}: {exc}") from exc
        if not np.all(np.isfinite(td)):
            raise DivergenceError(f"non-finite TD error at step {self.t}")
        if exploring:
            self.replay.update_priorities(batch.indices, td)  # Alg. 1 l. 16–17
        else:
            _update_without_swaps(self.replay, batch.indices, td)
        self.n_updates += 1

    def evaluate(self) -> list[float]:
        """Deterministic evaluation: ``eval_episodes`` episodes without noise."""
        from refcla.envs import flat_observation

        returns = []
        for _ in range(self.config.eval_episodes):
            ts = self.eval_env.reset()
            total = 0.0
            while not ts.last():
                ts = self.eval_env.step(self.agent.act(flat_observation(ts)))
                total += float(ts.reward)
            returns.append(total)
        return returns

    # -- the run ----------------------------------------------------------------------
    def run(self, out: str | os.PathLike | None = None, progress: bool = False) -> dict:
        """The episode loop, Alg. 1 l. 5–26: train until ``config.steps``; return the summary.

        Episodes run until ``steps`` environment steps have been taken (the paper's episode
        count M is not a parameter); evaluations and checkpoints happen between episodes.
        Results go to ``out`` (see the module docstring) when it is given.
        """
        c = self.config
        out_dir = Path(out) if out is not None else None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            (out_dir / "config.json").write_text(json.dumps(c.to_dict(), indent=2) + "\n")
        logs = _CsvLogs(out_dir, self.log) if out_dir is not None else None
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=c.steps, initial=self.t, unit="step", dynamic_ncols=True)
        start = time.perf_counter() - self.wall
        try:
            while self.t < c.steps:
                t0 = self.t
                ret, length = self._run_episode(c.steps)
                self.episode += 1
                self.log.episodes.append((self.episode, self.t, ret, length))
                if logs is not None:
                    logs.episode(self.log.episodes[-1])
                if self.t >= self.next_eval or self.t >= c.steps:
                    r = self.evaluate()
                    self.log.evals.append((self.t, float(np.mean(r)), min(r), max(r)))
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
        target = EVAL_TARGET.get(self.config.task, self.spec.solved_threshold)
        first_hit = None
        if target is not None:
            first_hit = next((e[0] for e in self.log.evals if e[1] >= target), None)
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
            "final_eval_return": self.log.evals[-1][1] if self.log.evals else None,
            "best_eval_return": max((e[1] for e in self.log.evals), default=None),
            "wall_time_s": self.wall,
            "steps_per_s": self.t / self.wall if self.wall > 0 else None,
            "refcla_version": __version__,
        }

    def write_results(self, out_dir: Path, summary: dict) -> None:
        """Write lifetimes.npz and summary.json (the CSV logs are written as the run goes)."""
        np.savez_compressed(out_dir / "lifetimes.npz", **self.lifetime_arrays())
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    def lifetime_arrays(self) -> dict:
        """Arrays for Figs. 4–5: lifetimes at overwrite and the frozen-boundary records."""
        arrays: dict = {}
        tracker = getattr(self.replay, "lifetime", None)
        if tracker is not None:
            arrays.update(
                lifetime=tracker.lifetimes(),
                birth=tracker.births(),
                overwrite_step=tracker.overwrite_steps(),
                swaps=tracker.swap_counts(),
            )
        records = getattr(self.replay, "boundary_records", None)
        if callable(records):
            for k, v in records().items():
                arrays[f"boundary_{k}"] = np.asarray(v)
        return arrays

    # -- checkpoints --------------------------------------------------------------------
    def state(self) -> dict:
        """Everything needed to continue bit for bit (taken at an episode boundary)."""
        return {
            "refcla_version": __version__,
            "config": self.config.to_dict(),
            "t": self.t,
            "episode": self.episode,
            "n_updates": self.n_updates,
            "next_eval": self.next_eval,
            "next_checkpoint": self.next_checkpoint,
            "wall": self.wall,
            "log": self.log,
            "agent": self.agent.state_dict(),
            "replay": self.replay,
            "noise": self.noise,
            "beta": self.beta,
            "rngs": [g.bit_generator.state for g in self._rngs()],
            "env_random": _env_random_state(self.env),
            "eval_env_random": _env_random_state(self.eval_env),
        }

    def _rngs(self) -> list[np.random.Generator]:
        return [self.noise_rng, self.sample_rng, self.warmup_rng]

    def save(self, path: str | os.PathLike) -> None:
        """Write a checkpoint atomically."""
        save_checkpoint(path, self.state())

    @classmethod
    def resume(cls, path: str | os.PathLike) -> Trainer:
        """Rebuild a trainer from a checkpoint written by :meth:`save`."""
        state = load_checkpoint(path)
        if not isinstance(state, dict) or "config" not in state or "agent" not in state:
            raise CheckpointError(f"{path} is not a refcla training checkpoint")
        trainer = cls(TrainConfig.from_dict(state["config"]))
        trainer.t = state["t"]
        trainer.episode = state["episode"]
        trainer.n_updates = state["n_updates"]
        trainer.next_eval = state["next_eval"]
        trainer.next_checkpoint = state["next_checkpoint"]
        trainer.wall = state["wall"]
        trainer.log = state["log"]
        trainer.agent.load_state_dict(state["agent"])
        trainer.replay = state["replay"]
        trainer.noise = state["noise"]
        trainer.beta = state["beta"]
        for g, s in zip(trainer._rngs(), state["rngs"], strict=True):
            g.bit_generator.state = s
        _set_env_random_state(trainer.env, state["env_random"])
        _set_env_random_state(trainer.eval_env, state["eval_env_random"])
        return trainer


def _update_without_swaps(replay: object, indices: np.ndarray, td: np.ndarray) -> None:
    """Priority update with CLA switched off (after ``explore_until``, paper Fig. 5)."""
    inner = getattr(replay, "per", None)
    (inner if inner is not None else replay).update_priorities(indices, td)


def _env_random_state(env: object) -> object:
    """The state of the random stream an environment's resets draw from."""
    task = env.task
    if isinstance(getattr(task, "rng", None), np.random.Generator):
        return task.rng.bit_generator.state
    return task.random.get_state()  # dm_control suite tasks: a RandomState


def _set_env_random_state(env: object, state: object) -> None:
    task = env.task
    if isinstance(getattr(task, "rng", None), np.random.Generator):
        task.rng.bit_generator.state = state
    else:
        task.random.set_state(state)


def _int_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def train(config: TrainConfig, out: str | os.PathLike | None = None, progress: bool = False):
    """Run Algorithm 1 with ``config``; results go to ``out`` (see :meth:`Trainer.run`)."""
    return Trainer(config).run(out, progress=progress)
