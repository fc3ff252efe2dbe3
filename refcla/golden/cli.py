"""``refcla golden verify | generate | check`` and ``refcla conformance``.

Only argparse is imported here: each handler imports its implementation when it runs,
so building the ``refcla`` parser stays free of NumPy, Numba and MuJoCo.
``refcla.cli.build_parser`` adds the two commands with::

    add_golden_parser(sub)
    add_conformance_parser(sub)

Exit codes: 0 all green (skips allowed); 1 a case failed, a golden file is bad
(``GoldenFormatError``) or the adapter broke (``AdapterError``); 2 a usage error (a bad
``--timeout``, ``--timeout`` without ``--exec``, an unknown ``--convention`` name or value,
``generate --out`` that is not a folder or cannot be written, an unknown unit). A case
that differs only by a named convention is not a failure. Every failure is one line on stderr,
``refcla golden ACTION: FAILED: ErrorClass: message``, naming the file or argument.
"""

from __future__ import annotations

import argparse
import re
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
    from refcla.golden.conventions import parse_conventions

    try:
        conventions = parse_conventions(args.convention or [])
    except ValueError as exc:
        return _fail("check", exc, 2)
    try:
        report = check_adapter(
            args.adapter,
            args.exec_cmd,
            args.data,
            _units(args.units),
            include_slow=args.slow,
            timeout=args.timeout,
            conventions=conventions,
            precision=args.precision,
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
    q.add_argument(
        "--convention",
        action="append",
        default=None,
        metavar="NAME=VALUE",
        help="check against the cases as refcla computes them under this alternative of an "
        "open convention (repeatable; names and values: docs/cross-check.md, Conventions), "
        "e.g. max_priority=current",
    )
    q.add_argument(
        "--precision",
        choices=("float64", "float32"),
        default=None,
        help="compare as a port computing in this precision: float32 takes tolerances "
        "from float32 rounding (docs/cross-check.md, section 3a); default: the adapter's "
        "declared precision, else float64",
    )
    common(q)
    q.set_defaults(func=_cmd_check)

    from refcla.golden.statistical import add_arguments

    q = sub.add_parser(
        "stat", help="statistical check of a sampler that draws its own randomness (chi-squared)"
    )
    add_arguments(q)
    q.set_defaults(func=_cmd_stat)
    return p


def _cmd_stat(args: argparse.Namespace) -> int:
    from refcla.golden.statistical import run_from_args

    return run_from_args(args)


class _Tally:
    """A pytest plugin object: counts outcomes and keeps what reproduces each failure."""

    def __init__(self) -> None:
        self.counts = {"passed": 0, "failed": 0, "skipped": 0}
        self.failures: list[tuple[str, str]] = []  # (test name, @reproduce_failure line)
        self.conventions: list[tuple[str, str]] = []  # (test name, "convention: ...")

    def pytest_runtest_logreport(self, report: object) -> None:
        """Count the call phase, and failures or skips of setup too."""
        when, outcome = report.when, report.outcome  # type: ignore[attr-defined]
        if when == "call" and getattr(report, "wasxfail", "").startswith("convention:"):
            self.counts["convention"] = self.counts.get("convention", 0) + 1  # PK8
            self.conventions.append(
                (report.nodeid.split("::")[-1], report.wasxfail)  # type: ignore[attr-defined]
            )
            return
        if when == "call" or (when == "setup" and outcome != "passed"):
            self.counts[outcome] = self.counts.get(outcome, 0) + 1
            if outcome == "failed":
                text = getattr(report, "longreprtext", "")
                found = re.search(r"@reproduce_failure\([^)]*\)", text)
                blob = found.group(0) if found else ""
                name = report.nodeid.split("::")[-1]  # type: ignore[attr-defined]
                self.failures.append((name, blob))

    def pytest_collectreport(self, report: object) -> None:
        """A module that fails to import counts as a failure."""
        if report.outcome == "failed":  # type: ignore[attr-defined]
            self.counts["failed"] += 1
            self.failures.append((report.nodeid or "collection", ""))  # type: ignore[attr-defined]


def _rerun_command(args: argparse.Namespace, profile: str, seed: int | None, name: str) -> str:
    import shlex

    cmd = ["refcla", "conformance"]
    if args.adapter:
        cmd += ["--adapter", args.adapter]
    if args.exec_cmd:
        cmd += ["--exec", args.exec_cmd]
    cmd += ["--profile", profile, "--", "-k", name]
    if seed is not None:
        cmd += ["--hypothesis-seed", str(seed)]
    return shlex.join(cmd)


def _cmd_conformance(args: argparse.Namespace) -> int:
    import os
    import random
    import tempfile
    import time

    import pytest

    if args.timeout is not None and args.exec_cmd is None:
        print("refcla conformance: error: --timeout applies to --exec only", file=sys.stderr)
        return 2
    profile = args.profile or os.environ.get("HYPOTHESIS_PROFILE") or "dev"
    extra = list(args.pytest_args or [])
    if extra[:1] == ["--"]:
        extra = extra[1:]
    seed = None
    if profile not in ("dev", "ci"):  # refcla.golden.conformance.plugin.DERANDOMIZED
        given = [a for a in extra if a.startswith("--hypothesis-seed")]
        if given:
            text = given[0].partition("=")[2] or extra[extra.index(given[0]) + 1]
            seed = int(text) if text.isdigit() else None
        else:
            seed = random.SystemRandom().randrange(2**32)
            extra += ["--hypothesis-seed", str(seed)]
    argv = [
        "--pyargs",
        "refcla.golden.conformance",
        "-p",
        "refcla.golden.conformance.plugin",
        "-p",
        "no:cacheprovider",
        "--conformance-profile",
        profile,
    ]
    argv += ["-v"] if args.verbose else (["-qq", "--tb=line"] if args.quiet else ["-q"])
    if args.adapter:
        argv += ["--adapter", args.adapter]
    if args.exec_cmd:
        argv += ["--adapter-exec", args.exec_cmd]
    if args.timeout is not None:
        argv += ["--adapter-timeout", repr(args.timeout)]
    if args.database:
        argv += ["--conformance-database", args.database]
    argv += extra
    tally = _Tally()
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="refcla-hypothesis-") as home:
        # Hypothesis keeps caches under its home folder (./.hypothesis by default).
        argv[argv.index("--pyargs") : argv.index("--pyargs")] = [
            "--conformance-home",
            args.database or home,
        ]
        code = int(pytest.main(argv, plugins=[tally]))
    c = tally.counts
    who = args.adapter or args.exec_cmd or "refcla"
    mode = "derandomized" if seed is None else f"seed {seed}"
    conv = f", {c['convention']} differ only by a convention" if c.get("convention") else ""
    print(
        f"refcla conformance {who}: {c['passed']} passed, {c['failed']} failed, "
        f"{c['skipped']} skipped{conv} (profile {profile}, {mode}) in "
        f"{time.perf_counter() - start:.1f} s"
    )
    for name, why in tally.conventions:
        print(f"{name}: {why}")
    for name, blob in tally.failures:
        print(f"reproduce {name}: {_rerun_command(args, profile, seed, name)}")
        if blob:
            print(f"  or decorate the test with {blob}")
    return code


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
        "--timeout",
        type=_seconds,
        default=None,
        metavar="SECONDS",
        help="seconds the --exec command has for each response (default 60); after the "
        "first timeout it is killed and the remaining properties fail with the cause",
    )
    p.add_argument(
        "--profile",
        default=None,
        choices=("dev", "ci", "thorough"),
        help="Hypothesis profile (default: $HYPOTHESIS_PROFILE or dev)",
    )
    p.add_argument(
        "--database",
        default=None,
        metavar="DIR",
        help="keep Hypothesis's example database and caches in DIR (default: a temporary "
        "folder, removed afterwards; nothing is written to the working directory)",
    )
    loud = p.add_mutually_exclusive_group()
    loud.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="only the one-line count and how to reproduce each failure",
    )
    loud.add_argument("-v", "--verbose", action="store_true", help="one line per property")
    p.add_argument(
        "pytest_args", nargs=argparse.REMAINDER, help="further pytest arguments (after --)"
    )
    p.set_defaults(func=_cmd_conformance)
    return p
