r"""float32 against float64 on the same mini-batches: does the float32 path drift?

The precision comparison (``validation/precision.py``, decision V30) found float32 runs
learning worse on IDP over 10 paired seeds. A closed-loop run cannot tell a defect of the
float32 path from chaos: once two runs act differently they see different data. This
script opens the loop. One float64 run (the *master*, a plain ``Trainer``) chooses the
actions, fills the buffer and draws every mini-batch; three *shadow* agents are updated
on exactly the master's mini-batches and IS weights, and never act:

* ``cast64``: float64 arithmetic, started from the master's initial parameters rounded
  to float32 (the only difference from the master is that one rounding at the start);
* ``store32``: as ``cast64``, and after every update its four networks and both
  optimisers' moments are rounded to float32 (float32 *storage*, float64 arithmetic);
* ``float32``: the float32 path itself (``dtype = float32``), from the same start.

Every ``--every`` updates it records, for each pair of agents, the relative distance of
the critic and actor parameters, :math:`\lVert\theta_a - \theta_b\rVert /
\lVert\theta_b\rVert`, and of the TD errors on the current mini-batch, :math:`\sum
|\delta_a - \delta_b| / \sum |\delta_b|`; the master's TD errors are those it trained on.

How to read it. ``master`` − ``cast64`` is the growth of a one-off float32-sized
perturbation under float64 arithmetic on fixed data. ``cast64`` − ``store32`` adds a
float32 rounding of the state at every update, which is what a correct float32 path
cannot avoid. A correct float32 path should then stay about as close to ``cast64`` as
``store32`` does (float32 arithmetic adds rounding of the same size inside each update);
a defect (a term computed differently, an update lost to rounding, an optimiser state
that drifts) shows as ``float32`` moving away from both while ``store32`` stays close.

Output: ``validation/figures/precision_shadow.csv`` (one row per seed, checkpoint and
pair) and a table of the final distances on standard output.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable

import numpy as np
from _common import FIGURES, write_csv

from refcla.agent import DDPG
from refcla.run.config import TrainConfig
from refcla.run.train import Trainer

#: The pairs compared (first against second).
PAIRS = (
    ("master", "cast64"),
    ("cast64", "store32"),
    ("cast64", "float32"),
    ("store32", "float32"),
)
COLUMNS = (
    "seed",
    "update",
    "step",
    "pair",
    "critic_distance",
    "actor_distance",
    "td_distance",
)


def _round_to_float32(agent: DDPG) -> None:
    """Round a float64 agent's networks and optimiser moments to float32 values in place."""
    for net in (agent.actor, agent.critic, agent.actor_target, agent.critic_target):
        p = net.params
        p[...] = p.astype(np.float32)
    for opt in (agent.actor_optimizer, agent.critic_optimizer):
        for arr in opt.moments:
            arr[...] = arr.astype(np.float32)


def _shadow(master: DDPG, dtype: type, round_start: bool = True) -> DDPG:
    """An agent of ``dtype`` with the master's configuration and its parameters, rounded
    to float32 unless ``round_start`` is False (targets equal to the networks, fresh
    optimisers)."""
    p = master.get_parameters()
    start_dtype = np.float32 if round_start else dtype
    start = {name: p[name].astype(start_dtype).astype(dtype) for name in ("actor", "critic")}
    return DDPG.from_parameters(
        master.obs_dim,
        master.act_dim,
        master.action_bound,
        config=master.agent_config,
        dtype=dtype,
        **start,
    )


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """Relative L2 distance of two parameter vectors (in float64)."""
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    return float(np.linalg.norm(a64 - b64) / np.linalg.norm(b64))


def run_seed(config: TrainConfig, every: int) -> list[dict]:
    """Train one master run of ``config`` (float64) with its three shadows; the rows."""
    if config.dtype != "float64":
        raise ValueError("the master run must be float64")
    trainer = Trainer(config)
    master = trainer.agent
    # The master starts from its own float64 initialisation; the shadows from its rounding.
    shadows = {
        "cast64": _shadow(master, np.float64),
        "store32": _shadow(master, np.float64),
        "float32": _shadow(master, np.float32),
    }
    rows: list[dict] = []
    master_update: Callable = master.update

    def update(batch, weights) -> np.ndarray:
        td_master = master_update(batch, weights)
        tds = {"master": td_master}
        for name, agent in shadows.items():
            tds[name] = agent.update(batch, weights).astype(np.float64)
            if name == "store32":
                _round_to_float32(agent)
        if master.updates % every == 0:
            agents = {"master": master, **shadows}
            for a, b in PAIRS:
                pa, pb = agents[a].get_parameters(), agents[b].get_parameters()
                rows.append(
                    {
                        "seed": config.seed,
                        "update": master.updates,
                        "step": trainer.t,
                        "pair": f"{a}-{b}",
                        "critic_distance": _distance(pa["critic"], pb["critic"]),
                        "actor_distance": _distance(pa["actor"], pb["actor"]),
                        "td_distance": float(
                            np.abs(tds[a] - tds[b]).sum() / max(np.abs(tds[b]).sum(), 1e-300)
                        ),
                    }
                )
        return td_master

    master.update = update  # the Trainer calls self.agent.update: route it through here
    trainer.run()
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the shadow comparison for the given seeds and write ``precision_shadow.csv``."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="inverted_double_pendulum")
    ap.add_argument("--scheme", default="per+cla")
    ap.add_argument("--capacity", type=int, default=669)
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--every", type=int, default=500, help="updates between records")
    args = ap.parse_args(argv)
    base = TrainConfig(
        task=args.task,
        scheme=args.scheme,
        capacity=args.capacity,
        steps=args.steps,
        eval_every=2_000,
        eval_episodes=3,
        stop_at_target=True,
        checkpoint_every=0,
        dtype="float64",
    )
    rows: list[dict] = []
    for seed in args.seeds:
        rows += run_seed(dataclasses.replace(base, seed=seed), args.every)
        last = {r["pair"]: r for r in rows if r["seed"] == seed}
        for pair, r in last.items():
            print(
                f"seed {seed}, update {r['update']}: {pair:16s} critic {r['critic_distance']:.2e}"
                f"  actor {r['actor_distance']:.2e}  TD {r['td_distance']:.2e}",
                flush=True,
            )
    write_csv(FIGURES / "precision_shadow.csv", rows, COLUMNS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
