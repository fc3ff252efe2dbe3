"""The ``refcla`` command line: ``refcla train | sweep | golden | memory | bench``.

The parser is built from the standard library only, and each sub-command imports
its implementation when it runs, so ``refcla --help`` and ``refcla --version``
never load NumPy, Numba or MuJoCo.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from refcla import __version__

TASKS = ("inverted_pendulum", "inverted_double_pendulum")
ALL_TASKS = TASKS + ("cartpole:balance", "cartpole:balance_sparse", "cartpole:two_poles")
SCHEMES = ("uniform", "per", "per+cla", "per+smallest")


def _cmd_memory(args: argparse.Namespace) -> int:
    from refcla import memory

    report = memory.memory_report(
        task=args.task, scheme=args.scheme, capacity=args.capacity, n_segments=args.segments
    )
    print(memory.format_report(report, as_json=args.json))
    return 0


def _parse_value(text: str) -> object:
    import json

    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _cmd_train(args: argparse.Namespace) -> int:
    import json

    from refcla.train import DivergenceError, TrainConfig, Trainer

    if args.resume:
        trainer = Trainer.resume(args.resume)
        out = args.out or str(__import__("pathlib").Path(args.resume).parent)
    else:
        fields: dict = {}
        if args.config:
            with open(args.config) as fh:
                fields.update(json.load(fh))
        for name in ("task", "scheme", "capacity", "steps", "seed", "phi", "dtype"):
            value = getattr(args, name)
            if value is not None:
                fields[name] = value
        for item in args.set or []:
            key, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
            fields[key.replace("-", "_")] = _parse_value(value)
        config = TrainConfig.from_dict(fields)
        config.validate()
        out = args.out or (
            f"runs/{config.task}-{config.scheme}-N{config.resolved_capacity()}-seed{config.seed}"
        )
        trainer = Trainer(config)
    try:
        summary = trainer.run(out, progress=not args.no_progress)
    except DivergenceError as exc:
        print(f"refcla train: diverged: {exc}; last good checkpoint kept in {out}", file=sys.stderr)
        return 3
    print(json.dumps(summary, indent=2))
    print(f"results in {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``refcla`` command."""
    parser = argparse.ArgumentParser(
        prog="refcla",
        description="Reference PER + CLA (Shen & Tsai, SiPS 2019) in DDPG on dm_control.",
    )
    parser.add_argument("--version", action="version", version=f"refcla {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("train", help="train DDPG with a replay scheme (Algorithm 1)")
    p.add_argument("--task", choices=ALL_TASKS, default=None, help="default: inverted_pendulum")
    p.add_argument("--scheme", choices=SCHEMES, default=None, help="default: per+cla")
    p.add_argument("--capacity", type=int, default=None, help="buffer size N (task default)")
    p.add_argument("--steps", type=int, default=None, help="environment steps (default 50000)")
    p.add_argument("--seed", type=int, default=None, help="root seed (default 0)")
    p.add_argument("--phi", type=float, default=None, help="CLA segmentation fraction φ")
    p.add_argument("--dtype", choices=("float64", "float32"), default=None)
    p.add_argument("--out", default=None, help="output folder (default runs/...)")
    p.add_argument("--config", default=None, help="JSON file of TrainConfig fields")
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="any TrainConfig field, repeatable"
    )
    p.add_argument("--resume", default=None, help="continue from a checkpoint file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("memory", help="Eq. (10) and Table I memory accounting")
    p.add_argument("--task", choices=TASKS, default="inverted_double_pendulum")
    p.add_argument("--scheme", choices=SCHEMES, default="per+cla")
    p.add_argument("--capacity", type=int, default=669, help="buffer size N (or M for PER)")
    p.add_argument("--segments", type=int, default=16, help="number of segments S")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_memory)

    from refcla.golden.cli import add_conformance_parser, add_golden_parser
    from refcla.sweep import add_sweep_parser

    add_sweep_parser(sub)
    add_golden_parser(sub)
    add_conformance_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``refcla`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # refcla never renders: keep dm_control from probing for a display on import.
    os.environ.setdefault("MUJOCO_GL", "disable")
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, FileNotFoundError) as exc:
        print(f"refcla {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
