"""The ``refcla`` command line: ``refcla train | sweep | golden | memory | bench``.

The parser is built from the standard library only, and each sub-command imports
its implementation when it runs, so ``refcla --help`` and ``refcla --version``
never load NumPy, Numba or MuJoCo.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from refcla import __version__

TASKS = ("inverted_pendulum", "inverted_double_pendulum")
SCHEMES = ("uniform", "per", "per+cla", "per+smallest")


def _cmd_memory(args: argparse.Namespace) -> int:
    from refcla import memory

    report = memory.memory_report(
        task=args.task, scheme=args.scheme, capacity=args.capacity, n_segments=args.segments
    )
    print(memory.format_report(report, as_json=args.json))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``refcla`` command."""
    parser = argparse.ArgumentParser(
        prog="refcla",
        description="Reference PER + CLA (Shen & Tsai, SiPS 2019) in DDPG on dm_control.",
    )
    parser.add_argument("--version", action="version", version=f"refcla {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("memory", help="Eq. (10) and Table I memory accounting")
    p.add_argument("--task", choices=TASKS, default="inverted_double_pendulum")
    p.add_argument("--scheme", choices=SCHEMES, default="per+cla")
    p.add_argument("--capacity", type=int, default=669, help="buffer size N (or M for PER)")
    p.add_argument("--segments", type=int, default=16, help="number of segments S")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_memory)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``refcla`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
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
