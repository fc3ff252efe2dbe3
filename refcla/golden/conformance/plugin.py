"""The pytest plugin of the conformance suite: ``--adapter``, ``--adapter-exec``, the
Hypothesis profiles and the ``adapter`` fixture.

Load it with ``-p refcla.golden.conformance.plugin`` (needed for the options when the suite is
collected with ``--pyargs``; pytest reads a package's ``conftest.py`` too late for
command-line options). The adapter may also come from the environment variables
``REFCLA_ADAPTER`` (``MODULE:OBJECT``) or ``REFCLA_ADAPTER_EXEC`` (a command).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest

DEFAULT_ADAPTER = "refcla.golden.adapters.refcla_adapter:RefclaAdapter"

_PROFILES = {"dev": 50, "ci": 500, "thorough": 10_000}

#: Profiles whose examples are fixed by the test alone (no seed, no database needed).
DERANDOMIZED = ("dev", "ci")


def pytest_addoption(parser: pytest.Parser) -> None:
    """Add ``--adapter``, ``--adapter-exec``, ``--conformance-profile``,
    ``--conformance-home`` and ``--conformance-database`` (once)."""
    group = parser.getgroup("refcla-conformance", "refcla conformance suite")
    try:
        group.addoption(
            "--adapter",
            default=None,
            metavar="MODULE:OBJECT",
            help="adapter under test (default: refcla's own)",
        )
        group.addoption(
            "--adapter-exec",
            default=None,
            metavar="CMD",
            help="a command speaking the JSON-lines adapter protocol",
        )
        group.addoption(
            "--adapter-timeout",
            default=None,
            type=float,
            metavar="SECONDS",
            help="seconds an --adapter-exec command has for each response (default 60)",
        )
        group.addoption(
            "--conformance-profile",
            default=None,
            choices=sorted(_PROFILES),
            help="Hypothesis profile (default: $HYPOTHESIS_PROFILE or dev)",
        )
        group.addoption(
            "--conformance-home",
            default=None,
            metavar="DIR",
            help="Hypothesis's home folder for caches (default: ./.hypothesis)",
        )
        group.addoption(
            "--conformance-database",
            default=None,
            metavar="DIR",
            help="keep Hypothesis's example database in DIR (default: none is kept)",
        )
    except ValueError:  # already added (plugin and conftest both loaded)
        pass


def pytest_configure(config: pytest.Config) -> None:
    """Register the dev/ci/thorough Hypothesis profiles if missing and load one.

    ``dev`` and ``ci`` are derandomized (the same examples on every run, so a failure
    reproduces by running again), ``thorough`` draws a fresh seed each run (pass
    ``--hypothesis-seed N`` to repeat one). None writes an example database unless
    ``--conformance-database DIR`` asks for one, so nothing lands in the working
    directory (no ``.hypothesis/``). Every failure prints its ``@reproduce_failure``
    blob. Without ``--conformance-profile`` or ``$HYPOTHESIS_PROFILE``, ``dev`` is loaded.
    """
    from hypothesis import HealthCheck, settings
    from hypothesis.database import DirectoryBasedExampleDatabase
    from hypothesis.errors import InvalidArgument

    for name, n in _PROFILES.items():
        try:
            settings.get_profile(name)
        except InvalidArgument:
            settings.register_profile(
                name,
                max_examples=n,
                deadline=None,
                derandomize=name in DERANDOMIZED,
                database=None,
                print_blob=True,
                suppress_health_check=[HealthCheck.too_slow],
            )
    home = _option(config, "--conformance-home")
    if home:
        from hypothesis.configuration import set_hypothesis_home_dir

        set_hypothesis_home_dir(home)
    chosen = _option(config, "--conformance-profile") or os.environ.get("HYPOTHESIS_PROFILE")
    if chosen not in _PROFILES:
        chosen = "dev"
    folder = _option(config, "--conformance-database")
    if folder:
        settings.register_profile(
            f"{chosen}+database",
            parent=settings.get_profile(chosen),
            database=DirectoryBasedExampleDatabase(folder),
        )
        settings.load_profile(f"{chosen}+database")
    else:
        settings.load_profile(chosen)


def pytest_unconfigure(config: pytest.Config) -> None:
    """Give Hypothesis its default home folder back after ``--conformance-home``."""
    if _option(config, "--conformance-home"):
        from hypothesis.configuration import set_hypothesis_home_dir

        set_hypothesis_home_dir(None)


def _option(config: pytest.Config, name: str) -> Any:
    try:
        return config.getoption(name)
    except ValueError:
        return None


@pytest.fixture(scope="session")
def adapter(request: pytest.FixtureRequest) -> Iterator[Any]:
    """The :class:`refcla.golden.adapter.Client` under test (session-wide)."""
    from refcla.golden.adapter import open_client

    spec = _option(request.config, "--adapter") or os.environ.get("REFCLA_ADAPTER")
    cmd = _option(request.config, "--adapter-exec") or os.environ.get("REFCLA_ADAPTER_EXEC")
    if spec is None and cmd is None:
        spec = DEFAULT_ADAPTER
    timeout = _option(request.config, "--adapter-timeout")
    client = open_client(spec, cmd, timeout=timeout if cmd is not None else None)
    yield client
    client.close()
