"""Benchmark of one environment step: refcla.envs against raw MuJoCo and Gymnasium.

For every task, microseconds per control step of:

* ``mj_step x k``: ``ctrl[:] = a; mujoco.mj_step(model, data, nstep=k)`` on refcla's
  model, with ``k`` the frame skip: the physical limit of the task;
* ``refcla``: ``refcla.envs.load(name).step(a)`` (``OrderedDict`` observation);
* ``refcla flat``: the same with ``flat_observation=True``;
* ``refcla gym api``: ``refcla.envs.GymnasiumAdapter`` ``step`` (5-tuple, flat obs);
* ``stock dm_control``: a stock ``dm_control.rl.control.Environment`` driving refcla's
  task with dm_control's defaults (``legacy_step=True``, spec-free ``set_control``,
  ``check_invalid_state``): what a plain dm_control port would cost;
* ``gymnasium``: ``gymnasium.make("<Task>-v4")`` (with its ``TimeLimit``,
  ``OrderEnforcing`` and ``PassiveEnvChecker`` wrappers), and ``gymnasium raw``: its
  ``.unwrapped`` env, when Gymnasium's MuJoCo environments are installed.

Episodes start from the tasks' reset distributions and take uniform random actions in
the action bounds (the same action stream for every variant). Each ``step`` call is
timed on its own with ``time.perf_counter_ns`` (resets are not timed; the timer's own
cost, printed, is included in every figure alike). Variants alternate within each
repeat so that all see the same machine load; the table gives the median over repeats
of the mean time per step, and the ratios are medians of the per-repeat ratios.

A second table splits the Python overhead of the stock ``control.Environment.step``
and of refcla's lean step into their parts (``timeit`` of each part on a fixed state).

Usage::

    OPENBLAS_NUM_THREADS=1 python validation/benchmarks/envs.py [--quick]

Writes ``results/envs.json`` next to this file.
"""

from __future__ import annotations

import argparse
import collections
import json
import platform
import statistics
import time
import timeit
import warnings
from pathlib import Path

import mujoco
import numpy as np

HERE = Path(__file__).resolve().parent
GYM_IDS = {
    "inverted_pendulum": "InvertedPendulum-v4",
    "inverted_double_pendulum": "InvertedDoublePendulum-v4",
}


def _gymnasium():
    try:
        import gymnasium
        import gymnasium.envs.mujoco  # noqa: F401  (needs gymnasium[mujoco])
    except ImportError:
        return None
    return gymnasium


def _fallen(name: str, data) -> bool:
    if name == "inverted_pendulum":
        return abs(float(data.qpos[1])) > 0.2
    if name == "inverted_double_pendulum":
        return float(data.site_xpos[0, 2]) <= 1.0
    return False


def _timer_overhead(n: int) -> float:
    clock = time.perf_counter_ns
    total = 0
    for _ in range(n):
        t0 = clock()
        total += clock() - t0
    return total / n / 1000.0


def _loop_dm(env, actions) -> float:
    """Mean microseconds per ``env.step`` of a dm_env environment."""
    clock = time.perf_counter_ns
    env.reset()
    total = 0
    for action in actions:
        t0 = clock()
        timestep = env.step(action)
        total += clock() - t0
        if timestep.last():
            env.reset()
    return total / len(actions) / 1000.0


def _loop_gym(env, actions, seed: int) -> float:
    """Mean microseconds per ``step`` of a Gymnasium-API environment."""
    clock = time.perf_counter_ns
    env.reset(seed=seed)
    total = 0
    for action in actions:
        t0 = clock()
        _, _, terminated, truncated, _ = env.step(action)
        total += clock() - t0
        if terminated or truncated:
            env.reset()
    return total / len(actions) / 1000.0


def _loop_raw(name: str, env, actions) -> float:
    """Mean microseconds per ``ctrl[:] = a; mj_step(m, d, k)`` along real episodes."""
    clock = time.perf_counter_ns
    model, data = env.physics.model.ptr, env.physics.data.ptr
    nstep = env.task_info.frame_skip
    step = mujoco.mj_step
    ctrl = data.ctrl
    env.reset()
    total = 0
    for i, action in enumerate(actions):
        t0 = clock()
        ctrl[:] = action
        step(model, data, nstep)
        total += clock() - t0
        if _fallen(name, data) or (i + 1) % 1000 == 0:
            env.reset()
    return total / len(actions) / 1000.0


def _variants(name: str, seed: int):
    """``{label: callable(actions) -> us/step}`` for task ``name``."""
    from dm_control import suite
    from dm_control.rl import control

    import refcla.envs as envs
    from refcla.envs.models import make_physics

    variants = collections.OrderedDict()
    raw_env = envs.load(name, seed=seed)
    variants["mj_step x k"] = lambda acts, e=raw_env: _loop_raw(name, e, acts)
    lean = envs.load(name, seed=seed)
    variants["refcla"] = lambda acts, e=lean: _loop_dm(e, acts)
    flat = envs.load(name, seed=seed, flat_observation=True)
    variants["refcla flat"] = lambda acts, e=flat: _loop_dm(e, acts)
    adapter = envs.GymnasiumAdapter.make(name, seed=seed)
    variants["refcla gym api"] = lambda acts, e=adapter: _loop_gym(e, acts, seed)
    if name in GYM_IDS:
        cls = {
            "inverted_pendulum": envs.InvertedPendulum,
            "inverted_double_pendulum": envs.InvertedDoublePendulum,
        }[name]
        physics = make_physics(name)
        stock = control.Environment(
            physics,
            cls(np.random.default_rng(seed)),
            n_sub_steps=cls.frame_skip,
            time_limit=1000 * cls.frame_skip * physics.timestep(),
        )
        gym = _gymnasium()
        if gym is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                wrapped = gym.make(GYM_IDS[name])
                raw = gym.make(GYM_IDS[name]).unwrapped
            variants["gymnasium"] = lambda acts, e=wrapped: _loop_gym(e, acts, seed)
            variants["gymnasium raw"] = lambda acts, e=raw: _loop_gym(e, acts, seed)
    else:
        domain, task = name.split(":")
        stock = suite.load(domain, task, task_kwargs={"random": seed})
    variants["stock dm_control"] = lambda acts, e=stock: _loop_dm(e, acts)
    return variants


def bench_steps(names: list[str], repeats: int, steps: int, seed: int = 0) -> list[dict]:
    import refcla.envs as envs

    rows = []
    for name in names:
        bound = envs.TASKS[name].action_bound
        actions = list(np.random.default_rng(seed).uniform(-bound, bound, size=(steps, 1)))
        variants = _variants(name, seed)
        for run in variants.values():  # warm-up: caches, first-call checks
            run(actions[: min(500, steps)])
        times = {label: [] for label in variants}
        for _ in range(repeats):
            for label, run in variants.items():
                times[label].append(run(actions))
        medians = {label: statistics.median(v) for label, v in times.items()}
        # Ratios per repeat (variants of one repeat ran back to back), then the median:
        # robust to load that changes between repeats.
        ratios = {}
        for other in ("gymnasium", "mj_step x k"):
            if other in times:
                per_repeat = [a / b for a, b in zip(times["refcla"], times[other], strict=True)]
                ratios[f"refcla/{other}"] = statistics.median(per_repeat)
        # Python overhead over the physics: time minus the raw mj_step time of the repeat.
        overhead = {
            label: statistics.median([a - b for a, b in zip(v, times["mj_step x k"], strict=True)])
            for label, v in times.items()
            if label != "mj_step x k"
        }
        rows.append(
            {
                "task": name,
                "median_us": medians,
                "median_ratio": ratios,
                "median_overhead_us": overhead,
                "repeats_us": times,
            }
        )
    return rows


def _timeit_us(fn, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def _breakdown_one(name: str, cls, number: int) -> dict:
    import dm_env
    from dm_control.rl import control

    import refcla.envs as envs
    from refcla.envs.models import make_physics

    physics = make_physics(name)
    task = cls(np.random.default_rng(0))
    stock = control.Environment(physics, task, n_sub_steps=cls.frame_skip)
    stock.reset()
    model, data = physics.model.ptr, physics.data.ptr
    action = np.zeros(1)
    lean = envs.load(name, seed=0)
    lean.reset()
    lean_task = lean.task
    flat = lean_task.flat_observation()
    obs = lean_task.split_observation(flat)
    ctrl = lean.physics.data.ptr.ctrl
    bad = lean.physics.data.ptr.warning.number[3:6]

    def ctx():
        with physics.check_invalid_state():
            pass

    def set_ctrl():
        ctrl[:] = action

    parts = collections.OrderedDict()
    parts["stock: task.before_step (physics.set_control)"] = _timeit_us(
        lambda: task.before_step(action, physics), number
    )
    parts["stock: check_invalid_state context"] = _timeit_us(ctx, number)
    parts["stock: legacy_step extra mj_step1"] = _timeit_us(
        lambda: mujoco.mj_step1(model, data), number
    )
    parts["stock: get_reward"] = _timeit_us(lambda: task.get_reward(physics), number)
    parts["stock: get_observation"] = _timeit_us(lambda: task.get_observation(physics), number)
    parts["stock: get_termination"] = _timeit_us(lambda: task.get_termination(physics), number)
    parts["stock: TimeStep"] = _timeit_us(
        lambda: dm_env.TimeStep(dm_env.StepType.MID, 1.0, 1.0, obs), number
    )
    parts["lean: check_action"] = _timeit_us(lambda: lean.check_action(action), number)
    parts["lean: ctrl[:] = action"] = _timeit_us(set_ctrl, number)
    parts["lean: task.transition (obs, reward, termination)"] = _timeit_us(
        lean_task.transition, number
    )
    parts["lean: split_observation (OrderedDict)"] = _timeit_us(
        lambda: lean_task.split_observation(flat), number
    )
    parts["lean: divergence check"] = _timeit_us(lambda: any(bad.tolist()), number)
    parts["lean: TimeStep"] = parts["stock: TimeStep"]
    parts["stock: sum of parts"] = sum(v for k, v in parts.items() if k.startswith("stock"))
    parts["lean: sum of parts"] = sum(
        v for k, v in parts.items() if k.startswith("lean") and "sum" not in k
    )
    return parts


def bench_breakdown(number: int) -> dict:
    """Cost of the parts of one step, stock dm_control step versus refcla's lean step."""
    import refcla.envs as envs

    return {
        "inverted_pendulum": _breakdown_one("inverted_pendulum", envs.InvertedPendulum, number),
        "inverted_double_pendulum": _breakdown_one(
            "inverted_double_pendulum", envs.InvertedDoublePendulum, number
        ),
    }


def main() -> None:
    import refcla.envs as envs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few, short repeats (smoke test)")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None, help="steps per repeat")
    args = ap.parse_args()
    repeats = args.repeats or (2 if args.quick else 7)
    steps = args.steps or (500 if args.quick else 5000)
    number = 2000 if args.quick else 20000

    names = list(envs.TASK_NAMES)
    timer = _timer_overhead(100000)
    rows = bench_steps(names, repeats, steps)
    breakdown = bench_breakdown(number)

    labels = []
    for row in rows:
        for label in row["median_us"]:
            if label not in labels:
                labels.append(label)
    print(f"us per env.step (median of {repeats} x {steps} steps; timer cost {timer:.2f} us)")
    header = f"{'task':26s}" + "".join(f"{label:>17s}" for label in labels)
    print(header + f"{'refcla/gym':>12s}{'refcla/mj':>11s}")
    for row in rows:
        med = row["median_us"]
        cells = "".join(
            f"{med[label]:17.2f}" if label in med else f"{'-':>17s}" for label in labels
        )
        gym_ratio = row["median_ratio"].get("refcla/gymnasium", float("nan"))
        mj_ratio = row["median_ratio"]["refcla/mj_step x k"]
        print(f"{row['task']:26s}{cells}{gym_ratio:12.2f}{mj_ratio:11.2f}")
    print()
    print("Python overhead over mj_step x k (us, median over repeats of the difference)")
    print(f"{'task':26s}" + "".join(f"{label:>17s}" for label in labels[1:]))
    for row in rows:
        over = row["median_overhead_us"]
        cells = "".join(
            f"{over[label]:17.2f}" if label in over else f"{'-':>17s}" for label in labels[1:]
        )
        print(f"{row['task']:26s}{cells}")
    print()
    print("Parts of one step (us, timeit min of 5)")
    for name, parts in breakdown.items():
        print(f"  {name}")
        for part, value in parts.items():
            print(f"    {part:52s}{value:8.2f}")

    gym = _gymnasium()
    result = {
        "benchmark": "envs",
        "repeats": repeats,
        "steps_per_repeat": steps,
        "timer_overhead_us": timer,
        "rows": rows,
        "breakdown_us": breakdown,
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "mujoco": mujoco.__version__,
            "gymnasium": None if gym is None else gym.__version__,
        },
        "machine": platform.machine(),
    }
    out = HERE / "results" / "envs.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {out.relative_to(HERE.parent.parent)}")


if __name__ == "__main__":
    main()
