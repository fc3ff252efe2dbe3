"""``refcla golden verify | generate | check`` and ``refcla conformance``.

Only argparse is imported here: each handler imports its implementation when it runs,
so building the ``refcla`` parser stays free of NumPy, Numba and MuJoCo.
The lead's ``refcla.cli.build_parser`` adds the two commands with::

    add_golden_parser(sub)
    add_conformance_parser(sub)
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_golden_parser", "add_conformance_parser"]


def _units(text: str | None) -> list[str] | None:
    return [u.strip() for u in text.split(",") if u.strip()] if text else None


def _print_report(report: object, as_json: bool) -> None:
    import json

    if as_json:
        print(json.dumps(report.to_json(), indent=2))  # type: ignore[attr-defined]
    else:
        print(report.format_table())  # type: ignore[attr-defined]


def _cmd_verify(args: argparse.Namespace) -> int:
    from refcla.golden.format import GoldenFormatError
    from refcla.golden.verify import verify

    try:
        report = verify(args.data, _units(args.units), include_slow=args.slow)
    except GoldenFormatError as exc:
        print(f"refcla golden verify: FAILED: {exc}", file=sys.stderr)
        return 1
    _print_report(report, args.json)
    return 0 if report.ok else 1


def _cmd_generate(args: argparse.Namespace) -> int:
    from refcla.golden.generate import generate

    generate(args.out, _units(args.units), log=print)
    print(f"golden files in {args.out}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from refcla.golden.adapter import AdapterError
    from refcla.golden.format import GoldenFormatError
    from refcla.golden.verify import check_adapter

    try:
        report = check_adapter(
            args.adapter, args.exec_cmd, args.data, _units(args.units), include_slow=args.slow
        )
    except (AdapterError, GoldenFormatError) as exc:
        print(f"refcla golden check: FAILED: {exc}", file=sys.stderr)
        return 1
    _print_report(report, args.json)
    return 0 if report.ok else 1


def add_golden_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``golden`` with its ``verify``, ``generate`` and ``check`` sub-commands."""
    p = subparsers.add_parser("golden", help="golden cases: verify, regenerate, cross-check")
    sub = p.add_subparsers(dest="golden_command", metavar="ACTION", required=True)

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--units", default=None, help="comma-separated units (default: all)")
        q.add_argument("--data", default=None, help="folder of case files (default: shipped)")
        q.add_argument("--slow", action="store_true", help="also run the slow cases")
        q.add_argument("--json", action="store_true", help="print the report as JSON")

    q = sub.add_parser("verify", help="check the installed refcla against the shipped files")
    common(q)
    q.set_defaults(func=_cmd_verify)

    q = sub.add_parser("generate", help="regenerate the golden files into a folder")
    q.add_argument("--out", required=True, help="output folder")
    q.add_argument("--units", default=None, help="comma-separated units (default: all)")
    q.set_defaults(func=_cmd_generate)

    q = sub.add_parser("check", help="run every case against another implementation")
    who = q.add_mutually_exclusive_group(required=True)
    who.add_argument(
        "--adapter",
        default=None,
        metavar="MODULE:OBJECT",
        help="a Python adapter object (a class is instantiated)",
    )
    who.add_argument(
        "--exec",
        dest="exec_cmd",
        default=None,
        metavar="CMD",
        help="a command speaking JSON lines over stdin/stdout",
    )
    common(q)
    q.set_defaults(func=_cmd_check)
    return p


def _cmd_conformance(args: argparse.Namespace) -> int:
    import pytest

    argv = [
        "--pyargs",
        "refcla.conformance",
        "-p",
        "refcla.conformance.plugin",
        "-p",
        "no:cacheprovider",
        "-q",
    ]
    if args.adapter:
        argv += ["--adapter", args.adapter]
    if args.exec_cmd:
        argv += ["--adapter-exec", args.exec_cmd]
    if args.profile:
        argv += ["--conformance-profile", args.profile]
    extra = list(args.pytest_args or [])
    if extra[:1] == ["--"]:
        extra = extra[1:]
    argv += extra
    return int(pytest.main(argv))


def add_conformance_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``conformance``: run refcla's Hypothesis property suite against an adapter."""
    p = subparsers.add_parser(
        "conformance", help="run the property suite against an implementation"
    )
    who = p.add_mutually_exclusive_group()
    who.add_argument(
        "--adapter",
        default=None,
        metavar="MODULE:OBJECT",
        help="a Python adapter (default: refcla's own)",
    )
    who.add_argument(
        "--exec",
        dest="exec_cmd",
        default=None,
        metavar="CMD",
        help="a command speaking the JSON-lines protocol",
    )
    p.add_argument(
        "--profile",
        default=None,
        choices=("dev", "ci", "thorough"),
        help="Hypothesis profile (default: $HYPOTHESIS_PROFILE or dev)",
    )
    p.add_argument(
        "pytest_args", nargs=argparse.REMAINDER, help="further pytest arguments (after --)"
    )
    p.set_defaults(func=_cmd_conformance)
    return p
