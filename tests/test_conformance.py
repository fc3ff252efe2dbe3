"""The conformance suite passes on refcla's adapter and fails on the broken one.

Each run is a fresh pytest in a subprocess, collected with ``--pyargs`` as a user would
run it from their own CI: the reference adapter with the derandomized ``ci`` profile, the
broken one with ``dev`` and a fixed seed, so both outcomes are fixed.
"""

from __future__ import annotations

import os
import subprocess
import sys

BROKEN = "refcla.golden.adapters.broken:BrokenAdapter"


def _run(args: list[str], env_extra: dict | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("REFCLA_ADAPTER")}
    env.update(env_extra or {})
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, env=env, timeout=600
    )


def test_suite_passes_on_the_reference_adapter():
    out = _run(
        ["-m", "pytest", "-q", "-p", "no:cacheprovider", "--pyargs", "refcla.conformance"],
        {
            "REFCLA_ADAPTER": "refcla.golden.adapters.refcla_adapter:RefclaAdapter",
            "HYPOTHESIS_PROFILE": "ci",
        },
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert " passed" in out.stdout and "failed" not in out.stdout


def test_suite_fails_on_the_broken_adapter_where_its_bugs_are():
    code = (
        "import argparse, sys; from refcla.golden.cli import add_conformance_parser;"
        "p = argparse.ArgumentParser(); s = p.add_subparsers(); add_conformance_parser(s);"
        "a = p.parse_args(sys.argv[1:]); sys.exit(a.func(a))"
    )
    # 50 examples with a fixed seed find every planted bug; the outcome is fixed.
    args = ["conformance", "--adapter", BROKEN, "--profile", "dev", "--", "-rf"]
    out = _run(["-c", code, *args, "--hypothesis-seed", "0"])
    assert out.returncode == 1, out.stdout[-3000:] + out.stderr[-2000:]
    failed = {
        line.split("::")[-1].split(" ")[0]
        for line in out.stdout.splitlines()
        if line.startswith("FAILED")
    }
    assert "test_find_returns_the_positive_leaf_whose_interval_holds_the_query" in failed
    assert "test_swaps_respect_the_frozen_region_and_conserve_the_buffer" in failed
    assert "test_sampling_distribution_matches_eq7" in failed
    assert "test_segmentation_partitions_the_buffer_as_alg2" not in failed
    assert "test_lifetimes_follow_the_experience" not in failed
