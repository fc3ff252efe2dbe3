"""``refcla golden verify | generate | check`` and ``refcla conformance``.

Only argparse is imported here: each handler imports its implementation when it runs,
so building the ``refcla`` parser stays free of NumPy, Numba and MuJoCo.
``refcla.cli.build_parser`` adds the two commands with::

    add_golden_parser(sub)
    add_conformance_parser(sub)

Exit codes: 0 all green (skips allowed); 1 a case failed, a golden file is bad
(``GoldenFormatError``) or the adapter broke (``AdapterError``); 2 a usage error (a bad
``--timeout``, ``--timeout`` without ``--exec``, ``generate --out`` that is not a folder or
cannot be written, an unknown unit). Every failure is one line on stderr,
``refcla golden ACTION: FAILED: ErrorClass: message``, naming the file or argument.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_golden_parser", "add_conformance_parser"]


def _units(text: str | None) -> list[str] | None:
    return [u.strip() for u in text.split(",") if u.strip()] if text else None


def _print_report(report: object, args: argparse.Namespace) -> None:
    """The JSON report, or the table (``-v``: every output) or, with ``-q``, the count."""
    import json

    if args.json:
        print(json.dumps(report.to_json(), indent=2))  # type: ignore[attr-defined]
    elif args.quiet:
        print(report.summary_line())  # type: ignore[attr-defined]
        for note in report.notes:  # type: ignore[attr-defined]
            print(f"note: {note}")
    else:
        print(report.format_table(verbose=args.verbose))  # type: ignore[attr-defined]


def _fail(action: str, exc: BaseException, code: int) -> int:
    """Print one line naming the error class and return the exit code."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    print(f"refcla golden {action}: FAILED: {type(exc).__name__}: {text}", file=sys.stderr)
    return code


def _seconds(text: str) -> float:
    """argparse type of ``--timeout``: a finite number of seconds > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return value


def _cmd_verify(args: argparse.Namespace) -> int:
    from refcla.golden.format import GoldenFormatError
    from refcla.golden.verify import verify

    try:
        report = verify(args.data, _units(args.units), include_slow=args.slow)
    except GoldenFormatError as exc:
        return _fail("verify", exc, 1)
    _print_report(report, args)
    return 0 if report.ok else 1


def _cmd_generate(args: argparse.Namespace) -> int:
    from refcla.golden.generate import generate

    try:
        generate(args.out, _units(args.units), log=print)
    except (ValueError, OSError) as exc:
        return _fail("generate", exc, 2)
    print(f"golden files in {args.out}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from refcla.golden.adapter import AdapterError
    from refcla.golden.format import GoldenFormatError
    from refcla.golden.verify import check_adapter

    if args.timeout is not None and args.exec_cmd is None:
        return _fail("check", ValueError("--timeout applies to --exec only"), 2)
    try:
        report = check_adapter(
            args.adapter,
            args.exec_cmd,
            args.data,
            _units(args.units),
            include_slow=args.slow,
            timeout=args.timeout,
        )
    except (AdapterError, GoldenFormatError) as exc:
        return _fail("check", exc, 1)
    _print_report(report, args)
    return 0 if report.ok else 1


def add_golden_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``golden`` with its ``verify``, ``generate`` and ``check`` sub-commands."""
    p = subparsers.add_parser("golden", help="golden cases: verify, regenerate, cross-check")
    sub = p.add_subparsers(dest="golden_command", metavar="ACTION", required=True)

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--units", default=None, help="comma-separated units (default: all)")
        q.add_argument(
            "--data",
            "--folder",
            dest="data",
            default=None,
            metavar="DIR",
            help="folder of case files (default: the shipped ones, checked against the "
            "digest refcla was built with; a given folder vouches for itself)",
        )
        q.add_argument("--slow", action="store_true", help="also run the slow cases")
        q.add_argument("--json", action="store_true", help="print the report as JSON")
        loud = q.add_mutually_exclusive_group()
        loud.add_argument(
            "-q", "--quiet", action="store_true", help="print only the one-line count"
        )
        loud.add_argument(
            "-v", "--verbose", action="store_true", help="a row per output of every unit"
        )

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
    q.add_argument(
        "--timeout",
        type=_seconds,
        default=None,
        metavar="SECONDS",
        help="seconds the --exec command has for each response (default 60); after the "
        "first timeout it is killed and the remaining cases are reported as not run",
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
