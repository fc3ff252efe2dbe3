"""The conformance suite passes on refcla's adapter and fails on the broken one.

Each run is a fresh pytest in a subprocess, collected with ``--pyargs`` as a user would
run it from their own CI: the reference adapter with the derandomized ``ci`` profile, the
broken one with ``dev`` and a fixed seed, so both outcomes are fixed.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

from hypothesis import given

from refcla.golden.conformance.test_cla_properties import swap_inputs

BROKEN = "refcla.golden.adapters.broken:BrokenAdapter"


def _run(args: list[str], env_extra: dict | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("REFCLA_ADAPTER")}
    env.update(env_extra or {})
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, env=env, timeout=600
    )


def test_suite_passes_on_the_reference_adapter():
    out = _run(
        ["-m", "pytest", "-q", "-p", "no:cacheprovider", "--pyargs", "refcla.golden.conformance"],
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
    # 50 derandomized examples find every planted bug; the outcome is fixed.
    args = ["conformance", "--adapter", BROKEN, "--profile", "dev", "--", "-rf"]
    out = _run(["-c", code, *args])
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


_CLI = (
    "import argparse, sys; from refcla.golden.cli import add_conformance_parser;"
    "p = argparse.ArgumentParser(); s = p.add_subparsers(); add_conformance_parser(s);"
    "a = p.parse_args(sys.argv[1:]); sys.exit(a.func(a))"
)


def _cli(args: list[str], cwd: Path, env_extra: dict | None = None):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("REFCLA_ADAPTER", "HYPO"))}
    env.update(env_extra or {})
    env["PYTHONPATH"] = os.pathsep.join([str(cwd), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-c", _CLI, "conformance", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def test_a_failure_says_how_to_reproduce_it_and_nothing_is_left_in_the_cwd(tmp_path):
    runs = [_cli(["--adapter", BROKEN, "-q", "--", "-k", "find_returns"], tmp_path) for _ in "ab"]
    out = runs[0].stdout
    assert runs[0].returncode == 1, out + runs[0].stderr
    assert "0 passed, 1 failed, 0 skipped (profile dev, derandomized)" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("reproduce "))
    assert "refcla conformance --adapter" in line and "-k test_find_returns" in line
    assert "@reproduce_failure(" in out
    # dev is derandomized: the same failing example on every run
    blobs = [[ln for ln in r.stdout.splitlines() if "@reproduce_failure" in ln] for r in runs]
    assert blobs[0] == blobs[1] and blobs[0]
    assert not (tmp_path / ".hypothesis").exists(), sorted(p.name for p in tmp_path.iterdir())


def test_a_random_profile_prints_its_seed(tmp_path):
    out = _cli(
        ["--adapter", BROKEN, "--profile", "thorough", "-q", "--", "-k", "find_returns"],
        tmp_path,
    )
    assert out.returncode == 1
    seed = out.stdout.split("seed ", 1)[1].split(")", 1)[0]
    assert f"--hypothesis-seed {seed}" in out.stdout


def test_the_count_is_printed_even_with_a_doubled_quiet(tmp_path):
    out = _cli(["-q", "--", "-q", "-k", "beta"], tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("refcla conformance refcla: 1 passed, 0 failed"), out.stdout


_FIFO_ONLY = '''
from refcla.golden.adapters.refcla_adapter import RefclaAdapter


class FifoOnly(RefclaAdapter):
    capabilities = {
        "methods": {
            "replay_writes": {"inputs": {"replacement": ["fifo"]}},
            "stratified_sample": {"inputs": {"weight_norm": ["global"]}},
        }
    }
    seen = set()

    def replay_writes(self, replacement, **kw):
        if replacement != "fifo":
            raise NotImplementedError("fifo only")
        return super().replay_writes(replacement=replacement, **kw)

    def stratified_sample(self, weight_norm, **kw):
        if weight_norm != "global":
            raise NotImplementedError("global only")
        return super().stratified_sample(weight_norm=weight_norm, **kw)


class MassesOnly(RefclaAdapter):
    """Stores only p^alpha, has no min tree and samples i.i.d. (checked on its indices)."""

    capabilities = {"min_tree": False, "sampler": "iid"}

    def replay_writes(self, alpha, **kw):
        out = super().replay_writes(alpha=alpha, **kw)
        out["leaf_masses"] = out.pop("priorities") ** alpha
        out["max_leaf_mass"] = out.pop("max_priority") ** alpha
        return out

    def stratified_sample(self, alpha, **kw):
        out = super().stratified_sample(alpha=alpha, **kw)
        out["leaf_masses"] = out.pop("priorities") ** alpha
        return out
'''


def test_a_missing_capability_narrows_the_property_instead_of_skipping_it(tmp_path):
    (tmp_path / "peer.py").write_text(_FIFO_ONLY)
    for name in ("FifoOnly", "MassesOnly"):
        out = _cli(
            ["--adapter", f"peer:{name}", "-v", "--", "-k", "new_items or stratified"], tmp_path
        )
        assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
        assert "test_new_items_get_the_historical_max_priority PASSED" in out.stdout
        assert "test_stratified_sampling_draws_one_leaf_per_stratum_with_eq8_weights PASSED" in (
            out.stdout
        )
        assert "2 passed, 0 failed, 0 skipped" in out.stdout


@given(swap_inputs())
def test_conformance_draws_only_states_alg2_can_produce(inp):
    lengths, lb = inp["lengths"], inp["lower_bounds"]
    assert lengths[0] >= 1  # rank 0 is always in segment 0
    for s in range(len(lengths) - 1):
        if lengths[s] == 0:
            assert lb[s] == lb[s + 1]
    assert lengths[-1] > 0 or lb[-1] == math.inf


_CONVENTION_PEER = '''
import numpy as np

from refcla.golden.adapters.refcla_adapter import RefclaAdapter


class OnePlusEps(RefclaAdapter):
    """p1 = 1 + eps (cpprb, TorchRL), FIFO, and no priorities: only the masses."""

    capabilities = {
        "methods": {
            "replay_writes": {"inputs": {"replacement": ["fifo"]}},
            "stratified_sample": {"absent": ["priorities"]},
        }
    }

    def __init__(self):
        super().__init__(conventions={"p1": "1+eps"})

    def stratified_sample(self, **kw):
        out = super().stratified_sample(**kw)
        del out["priorities"]
        return out
'''


def test_a_convention_difference_is_an_xfail_naming_it(tmp_path):
    """PK8: a port with p1 = 1 + eps is a convention in conformance too, and a declared
    absent ``priorities`` does not fail the sampling property."""
    (tmp_path / "peer.py").write_text(_CONVENTION_PEER)
    out = _cli(
        ["--adapter", "peer:OnePlusEps", "-q", "--", "-k", "new_items or stratified"], tmp_path
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert "1 passed, 0 failed, 0 skipped, 1 differ only by a convention" in out.stdout
    assert (
        "test_new_items_get_the_historical_max_priority: convention: differs from refcla's "
        "convention p1 (R4); passes under p1=1+eps"
    ) in out.stdout


def test_timeout_stops_a_hanging_exec_driver(tmp_path):
    """``--timeout`` reaches the ``--exec`` client: a driver that never answers fails the
    suite within seconds, not after the default 60 s per response."""
    import time

    hang = f"{sys.executable} -c 'import time; time.sleep(120)'"
    start = time.perf_counter()
    run = _cli(["--exec", hang, "--timeout", "1", "-q", "--", "-k", "find_returns"], tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "0 passed, 1 failed" in run.stdout
    assert time.perf_counter() - start < 50
    refused = _cli(["--adapter", BROKEN, "--timeout", "1"], tmp_path)
    assert refused.returncode == 2
    assert "--timeout applies to --exec only" in refused.stderr
