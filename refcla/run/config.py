"""``TrainConfig``: a training run's own settings composed with each layer's config.

A run is the replay layer's :class:`~refcla.replay.config.ReplayConfig`, the agent
layer's :class:`~refcla.agent.config.AgentConfig` and
:class:`~refcla.agent.config.NoiseConfig`, and the fields only the run has (task, scheme,
capacity, steps, seed, ...). Each config checks itself once, when it is built; a
``TrainConfig`` checks its own fields and the combinations across layers (``batch_size``
against the buffer). Nothing downstream re-validates, renames or substitutes a default:
the ``Trainer`` hands each layer its config as it is.

From Python::

    TrainConfig(steps=20_000, replay=ReplayConfig(phi=0.5))
    TrainConfig.flat(steps=20_000, phi=0.5)          # the same run, by flat field names

On disk and on the command line the config is one flat JSON object (``config.json``, the
checkpoint's ``config``, sweep specs, ``refcla train --set NAME=VALUE``): the field names
are unique across the layers, so :meth:`TrainConfig.from_dict` routes each key to the
config that has it, and :meth:`TrainConfig.to_dict` writes them back flat. This module
imports no NumPy (``refcla sweep`` checks a spec with it before any run starts).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

from refcla.agent.config import AgentConfig, NoiseConfig
from refcla.checks import check_bool, check_choice, check_dtype, check_int, is_real, show
from refcla.envs.tasks import TASK_NAMES, TASKS
from refcla.replay.config import ReplayConfig
from refcla.replay.memory import SCHEME_NAMES
from refcla.threads import check_threads

__all__ = ["TrainConfig", "LAYERS"]

#: The layer configs a ``TrainConfig`` composes: attribute name -> config class.
LAYERS: dict[str, type] = {"replay": ReplayConfig, "agent": AgentConfig, "noise": NoiseConfig}

#: The fields whose ``null`` in a file written before the layer configs means something
#: else now. ``tanh_c: null`` meant "the CLA module's default", which is ReplayConfig's
#: ``DEFAULT_C``: it is read as that. ``ou_dt: null`` meant the noise module's 1e-2, not
#: NoiseConfig's 1.0: it is refused with the value to write instead (decision RN3).
_NULL_MEANS_DEFAULT = ("tanh_c",)
_NULL_REFUSED = {"ou_dt": "write 0.01, the value null stood for"}


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Every setting of a training run (defaults: the paper's Sec. III-A)."""

    task: str = "inverted_pendulum"
    """Task name, a key of ``refcla.envs.tasks.TASKS``."""
    scheme: str = "per+cla"
    """Replay scheme: ``uniform``, ``per``, ``per+cla`` or ``per+smallest``."""
    capacity: int | None = None
    """Replay buffer size N (M for PER); ``None`` takes the task's ``default_capacity``."""
    steps: int = 50_000
    """Environment steps to run (training steps, evaluation excluded)."""
    seed: int = 0
    """Root seed of every random stream."""
    warmup: int = 1_000
    """Steps of uniform random actions before the first update (Alg. 1 'warms up')."""
    batch_size: int = 64
    """Mini-batch size K."""
    explore_until: int | None = None
    """Stop exploration noise and CLA swaps from this step on (paper Fig. 5); ``None``: never."""
    stop_at_target: bool = False
    """Stop exploration noise and CLA swaps at the first evaluation whose mean return reaches
    the task's ``eval_target`` (paper Fig. 5; protocol v1, decision V24)."""
    stop_when_solved: bool = False
    """End the run at the first episode where the trailing 100-episode training average
    reaches the task's solved threshold (the paper's criterion), once ``min_steps`` steps
    have run (protocol v1.2, decision V32)."""
    min_steps: int = 0
    """With ``stop_when_solved``: the run never ends before this step."""
    eval_every: int = 2_500
    """Run deterministic evaluation episodes every this many steps (at episode ends)."""
    eval_episodes: int = 3
    """Deterministic evaluation episodes per evaluation."""
    checkpoint_every: int = 10_000
    """Write a checkpoint every this many steps (at episode ends); 0 disables."""
    dtype: str = "float64"
    """Network and storage precision: ``float64`` or ``float32``."""
    threads: int | None = 1
    """BLAS threads for the run (``refcla.threads``): 1 keeps the bits independent of the
    machine; another count, or ``None`` (the machine's default), makes them depend on it."""
    terminal_reward: bool = True
    """Pay the reward on the terminating step (Gym v2/v4 semantics)."""
    bootstrap_truncation: bool = True
    """Bootstrap the TD target through time-limit truncations (``False``: a truncation is
    stored as terminal, ``d = 1``; the IP sensitivity study of protocol v1, decision V31)."""
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    """The replay layer's options (α, ε, β, S, C, φ, f, weight normalisation)."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    """DDPG's options (networks, learning rates, γ, τ, optimiser)."""
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    """The Ornstein–Uhlenbeck exploration noise (θ, σ, Δt)."""

    def __post_init__(self) -> None:
        """Check the run's own fields exactly and the combinations (decision CK5).

        ``TypeError`` for a wrong type (an int field rejects ``bool``, ``float`` and
        ``str``), ``ValueError`` for a value outside its range or an impossible
        combination (``batch_size`` larger than the buffer: no mini-batch could ever be
        drawn). The layer configs have checked theirs already. Each message names the
        field and the allowed range.
        """
        check_choice(self.task, "task", TASK_NAMES)
        check_choice(self.scheme, "scheme", SCHEME_NAMES)
        check_int(self.capacity, "capacity", 1, allow_none=True)
        check_int(self.steps, "steps", 1)
        check_int(self.seed, "seed", 0)
        check_int(self.warmup, "warmup", 0)
        check_int(self.batch_size, "batch_size", 1)
        check_int(self.explore_until, "explore_until", 0, allow_none=True)
        check_int(self.eval_every, "eval_every", 1)
        check_int(self.eval_episodes, "eval_episodes", 1)
        check_int(self.checkpoint_every, "checkpoint_every", 0)
        if not isinstance(self.dtype, str):
            raise TypeError(f"dtype must be one of ['float64', 'float32'], got {show(self.dtype)}")
        check_dtype(self.dtype)
        check_threads(self.threads)
        check_bool(self.terminal_reward, "terminal_reward")
        check_bool(self.bootstrap_truncation, "bootstrap_truncation")
        check_bool(self.stop_at_target, "stop_at_target")
        check_bool(self.stop_when_solved, "stop_when_solved")
        check_int(self.min_steps, "min_steps", 0)
        if self.min_steps > self.steps:
            raise ValueError(f"min_steps must be <= steps = {self.steps}, got {self.min_steps}")
        if self.stop_when_solved and TASKS[self.task].solved_threshold is None:
            raise ValueError(
                f"stop_when_solved needs a task with a solved threshold; {self.task!r} has none"
            )
        if self.stop_at_target and TASKS[self.task].eval_target is None:
            raise ValueError(
                f"stop_at_target needs a task with an evaluation target; {self.task!r} has none"
            )
        for name, kind in LAYERS.items():
            value = getattr(self, name)
            if not isinstance(value, kind):
                raise TypeError(f"{name} must be a {kind.__name__}, got {show(value)}")
        n = self.resolved_capacity()
        if self.batch_size > n:
            raise ValueError(
                f"batch_size ({self.batch_size}) must be <= capacity ({n}): a mini-batch is "
                "drawn only once the buffer holds batch_size transitions, so no update "
                "would ever happen"
            )

    # -- construction from flat names ---------------------------------------------------
    @classmethod
    def run_field_names(cls) -> tuple[str, ...]:
        """The run's own field names (the layer configs excluded), in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.name not in LAYERS)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Every flat field name: the run's own, then each layer's."""
        names = cls.run_field_names()
        for kind in LAYERS.values():
            names += kind.field_names()
        return names

    @classmethod
    def flat(cls, **fields: object) -> TrainConfig:
        """``TrainConfig`` from flat field names: ``TrainConfig.flat(steps=10, phi=0.5)``."""
        return cls.from_dict(fields)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of :meth:`to_dict`: each key goes to the config that has that field.

        Unknown keys raise ``ValueError`` naming them; values are taken as they are (no
        coercion: a JSON list for ``hidden`` becomes a tuple of the same elements, which
        ``AgentConfig`` then judges). ``"notes"`` (written by the run, derived from the
        fields) is ignored, and ``tanh_c: null`` from a file of refcla 0.2 means
        ``DEFAULT_C`` (decision RN3).
        """
        if not isinstance(d, dict):
            raise TypeError(f"a TrainConfig must be a JSON object of fields, got {show(d)}")
        names = cls.field_names()
        unknown = set(d) - set(names) - {"notes"}
        if unknown:
            raise ValueError(
                f"unknown TrainConfig fields: {sorted(unknown)}; known fields: {sorted(names)}"
            )
        for key, hint in _NULL_REFUSED.items():
            if key in d and d[key] is None:
                raise TypeError(f"{key} must be a finite real number > 0, got None ({hint})")
        d = {k: v for k, v in d.items() if not (k in _NULL_MEANS_DEFAULT and v is None)}
        kwargs = {k: d[k] for k in cls.run_field_names() if k in d}
        for name, kind in LAYERS.items():
            kwargs[name] = kind(**{k: d[k] for k in kind.field_names() if k in d})
        return cls(**kwargs)

    def to_dict(self) -> dict:
        """Every field, flat and JSON-ready (``hidden`` as a list)."""
        d = {k: getattr(self, k) for k in self.run_field_names()}
        for name in LAYERS:
            d.update(dataclasses.asdict(getattr(self, name)))
        d["hidden"] = list(self.agent.hidden)
        return d

    def replace(self, **fields: object) -> TrainConfig:
        """A copy with some flat fields changed (and checked)."""
        return self.from_dict({**self.to_dict(), **fields})

    # -- derived facts --------------------------------------------------------------------
    def resolved_capacity(self) -> int:
        """The buffer size N this run uses."""
        if self.capacity is not None:
            return int(self.capacity)
        return TASKS[self.task].default_capacity

    def notes(self) -> list[str]:
        """Legal but probably unintended settings, one sentence each (the CLI prints them).

        A run whose ``steps`` end before the first update (``warmup`` or ``batch_size``
        too large) is allowed, e.g. as a random-policy baseline, and noted here
        (decision CK6); so is a thread count whose bits depend on the machine (T11).
        ``config.json`` carries these notes under ``"notes"``, which :meth:`from_dict`
        ignores: they are derived from the fields.
        """
        notes = []
        first = max(self.warmup + 1, self.batch_size)
        if self.steps < first:
            notes.append(
                f"no network update will happen: the first comes at step {first} "
                f"(warmup {self.warmup}, batch_size {self.batch_size}), after steps = {self.steps}"
            )
        if self.threads != 1:
            count = "the machine's core count" if self.threads is None else "the thread count"
            notes.append(
                f"threads = {self.threads}: BLAS sums in another order than with one thread, "
                f"so this run's bits depend on {count} (decision T11)"
            )
        return notes

    def run_name(self) -> str:
        """Default run folder name: ``<task>-<scheme>-N<capacity>-seed<seed>[-<hash>]``.

        ``<hash>`` (8 hex digits) is added when any other field except ``steps`` differs
        from its default: the sha256 of the sorted JSON of those fields. Two configs that
        differ in anything but ``steps`` therefore never share a folder; ``steps`` is left
        out because a longer run of the same config extends it (``--resume --steps``;
        decision CK3).
        """
        base = f"{self.task}-{self.scheme}-N{self.resolved_capacity()}-seed{self.seed}"
        defaults = TrainConfig().to_dict()
        skip = ("task", "scheme", "capacity", "seed", "steps")
        diff = {}
        for k, v in self.to_dict().items():
            if k in skip:
                continue
            if isinstance(defaults[k], float) and is_real(v):
                v = float(v)
            if v != defaults[k]:
                diff[k] = v
        if not diff:
            return base
        blob = json.dumps(diff, sort_keys=True, separators=(",", ":")).encode()
        return f"{base}-{hashlib.sha256(blob).hexdigest()[:8]}"
