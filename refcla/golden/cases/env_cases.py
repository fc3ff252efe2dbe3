"""Generators of the environment trajectories and of the end-to-end regression case.

The actions of the trajectories are fixed inputs. To make them long and interesting
they were chosen by a linear feedback law run against refcla's own environments while
generating (the law is below); a port only replays them open loop.

The feedback runs on whatever MuJoCo build is installed, and another build moves a
trajectory by a few ulps. So that the *inputs* of a case do not depend on the build, each
action is rounded to the grid of 2^-12 and each tolerance up to a power of two: a new
MuJoCo release then changes only expected outputs, within their tolerance (decision G19).
"""

from __future__ import annotations

import math

import numpy as np

from refcla.golden.build import CaseFile, Draws

__all__ = ["build_envs", "build_end_to_end", "END_TO_END_CONFIG"]

#: Feedback gains on (x, sin θ1, sin θ2, ẋ, θ̇1, θ̇2) for the double pendulum and on the
#: observation (x, θ, ẋ, θ̇) for the single one, used only to choose the actions.
_IDP_GAINS = np.array([0.008, -1.137, -7.982, 0.269, -0.523, -1.04])
_IP_GAINS = np.array([0.5, 5.0, 0.5, 0.5])
#: Actions are multiples of 1 / _ACTION_GRID.
_ACTION_GRID = 2.0**12


def _actions(
    task: str, qpos_draws: np.ndarray, qvel_draws: np.ndarray, d: Draws, n: int = 200
) -> np.ndarray:
    from refcla import envs

    env = envs.load(task, seed=0, flat_observation=True)
    ts = env.reset_from_draws(qpos_draws, qvel_draws)
    obs = envs.flat_obs(ts)
    bound = 3.0 if task == "inverted_pendulum" else 1.0
    # All n noise draws up front: how many steps the feedback runs (a MuJoCo-dependent
    # fact) must not move the draw stream of the cases after this one.
    noise = 0.05 * d.normals(n)
    out = []
    for k in range(n):
        if task == "inverted_pendulum":
            a = _IP_GAINS @ obs
        else:
            a = _IDP_GAINS @ obs[[0, 1, 2, 5, 6, 7]]
        a = float(np.clip(a + noise[k], -bound, bound))
        a = round(a * _ACTION_GRID) / _ACTION_GRID  # a build-independent input (G19)
        out.append([a])
        ts = env.step(np.array([a]))
        obs = envs.flat_obs(ts)
        if ts.last():
            break
    while len(out) < n:  # pad: steps after a termination are never taken
        out.append([0.0])
    return np.array(out)


def _tolerance(inputs: dict) -> dict:
    """rtol 1e-6 and atol = max(1e-8, 1000 x the largest observation change that moving
    the first reset draw by 2^-44 causes), rounded up to a power of two.

    A chaotic trajectory gets a looser bound, and the bound does not move with the MuJoCo
    build. (A 1-ulp move, used before, can be absorbed by the first step's rounding and
    then hides the trajectory's sensitivity; 2^-44 is a few hundred ulps of a draw.)
    """
    from refcla.golden.adapters.refcla_adapter import RefclaAdapter

    adapter = RefclaAdapter()
    base = adapter.env_rollout(**inputs)
    draws = np.array(inputs["qpos_draws"], dtype=np.float64)
    draws[0] += 2.0**-44
    moved = adapter.env_rollout(**{**inputs, "qpos_draws": draws})
    n = min(base["n_steps"], moved["n_steps"])
    diff = np.abs(base["observations"][:n] - moved["observations"][:n])
    dev = float(np.max(diff, initial=0.0))
    return {"rtol": 1e-6, "atol": 2.0 ** math.ceil(math.log2(max(1e-8, 1e3 * dev)))}


def build_envs() -> CaseFile:
    """Reset from given draws, then step with the given actions (up to 200)."""
    f = CaseFile(
        unit="envs",
        algorithm="Gym MuJoCo inverted pendulum tasks as dm_control environments",
        paper_ref=["Sec. III-A"],
        description=(
            "Reset from raw draws (Gym's reset_model: qpos = qpos0 + U(-c, c) from uniforms "
            "u as -c + 2c u; qvel the same for the single pendulum, 0.1 z from normals for "
            "the double one), then step with the given actions (frame skip and physics as "
            "Gym's v2-v4 tasks; observation layout v4) until the episode terminates or the "
            "actions run out. Physics is deterministic, but another MuJoCo build or "
            "integrator order shifts the trajectories: rtol 1e-6 and atol = max(1e-8, 1000 "
            "times the largest change that a 1-ulp change of the first reset draw causes, "
            "rounded up to a power of two), so a chaotic trajectory gets a looser bound. "
            "The feedback actions are multiples of 2^-12, so that no input depends on the "
            "MuJoCo build that generated the file."
        ),
        notes={
            "InvertedPendulum": "Observation (x, theta, x', theta'), reward 1 while alive.",
            "InvertedDoublePendulum": "11 observations (x, sin, cos of both angles, "
            "velocities, clipped constraint forces); reward alive bonus minus distance and "
            "velocity penalties.",
            "FullLength": "The pendulum stays up for every given action.",
            "Termination": "The episode terminates early: discount 0 on the last step, which "
            "still pays the alive bonus (Gym v2-v4).",
            "UniformVelocityNoise": "Single pendulum: velocity reset noise is uniform.",
            "NormalVelocityNoise": "Double pendulum: velocity reset noise is 0.1 z, z normal.",
            "ActionClip": "Actions at the bound.",
        },
    )
    d = Draws(0x5EED000B)
    g = f.group("env_rollout")
    ip, idp = "inverted_pendulum", "inverted_double_pendulum"
    u, v = d.uniforms(2), d.uniforms(2)
    g.add(
        "inverted pendulum kept up for 100 steps",
        ["InvertedPendulum", "FullLength", "UniformVelocityNoise"],
        (
            inp := {
                "task": ip,
                "qpos_draws": u,
                "qvel_draws": v,
                "actions": _actions(ip, u, v, d, n=100),
            }
        ),
        **_tolerance(inp),
    )
    u, v = d.uniforms(2), d.uniforms(2)
    g.add(
        "inverted pendulum pushed at +3 until it falls",
        ["InvertedPendulum", "Termination", "ActionClip", "UniformVelocityNoise"],
        (inp := {"task": ip, "qpos_draws": u, "qvel_draws": v, "actions": np.full((200, 1), 3.0)}),
        **_tolerance(inp),
    )
    u, v = d.uniforms(3), d.normals(3)
    g.add(
        "inverted double pendulum under feedback until it falls",
        ["InvertedDoublePendulum", "Termination", "NormalVelocityNoise"],
        (inp := {"task": idp, "qpos_draws": u, "qvel_draws": v, "actions": _actions(idp, u, v, d)}),
        **_tolerance(inp),
    )
    u, v = d.uniforms(3), d.normals(3)
    g.add(
        "inverted double pendulum with zero force",
        ["InvertedDoublePendulum", "Termination", "NormalVelocityNoise"],
        (inp := {"task": idp, "qpos_draws": u, "qvel_draws": v, "actions": np.zeros((200, 1))}),
        **_tolerance(inp),
    )
    return f


#: The end-to-end run: per+cla on the inverted pendulum for 3,000 steps from seed 0.
END_TO_END_CONFIG = {
    "task": "inverted_pendulum",
    "scheme": "per+cla",
    "steps": 3000,
    "seed": 0,
    "eval_every": 1_000_000,
    "eval_episodes": 1,
    "checkpoint_every": 0,
}


def build_end_to_end() -> CaseFile:
    """A 3,000-step per+cla training run (refcla's own regression)."""
    f = CaseFile(
        unit="end_to_end",
        algorithm="Algorithm 1: DDPG with PER and CLA, a short training run",
        paper_ref=["Alg. 1", "Fig. 5"],
        description=(
            "refcla's own regression only, not a cross-check: the run draws its randomness "
            "from NumPy's PCG64 streams seeded by TrainConfig.seed and its numbers depend "
            "on the BLAS and CPU, so a port is not expected to reproduce it and "
            "'refcla golden check' skips it. A 3,000-step per+cla run on inverted_pendulum "
            "(N = 1000, K = 64, warm-up 1000, the paper's hyper-parameters) through "
            "refcla.run.train.TrainConfig and Trainer: episode returns and lengths, the number "
            "of updates, the histogram of lifetimes of overwritten experiences and the "
            "sha256 of the final parameters. Regenerate after a deliberate change of the "
            "training numerics."
        ),
        notes={
            "RefclaRegression": "Bit-for-bit regression of refcla on the generating platform "
            "with OPENBLAS_NUM_THREADS=1 (threaded BLAS sums in another order and the run "
            "drifts apart).",
        },
        refcla_only=True,
        slow=True,
    )
    g = f.group("end_to_end")
    g.add(
        "3,000 steps of per+cla on inverted_pendulum, seed 0",
        ["RefclaRegression"],
        {"config": dict(END_TO_END_CONFIG), "histogram_edges": np.arange(0, 3001, 250)},
    )
    return f
