"""``validation/run_protocol_v1.sh``: the seed-major campaign over the v1 sweeps.

Runs the script itself with ``validation.synthetic_run`` (files of a run in milliseconds)
and short runs, into a temporary results folder, so the loop is tested, not the training.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "validation" / "run_protocol_v1.sh"
ARGS = "--set steps=600 --run validation.synthetic_run:synthetic_run"
LINE = re.compile(r"sweep (\S+): (\d+) runs, (\d+) already complete, (\d+) completed now")

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _env(results: Path) -> dict:
    env = dict(os.environ, REFCLA_RESULTS=str(results), REFCLA_SWEEP_ARGS=ARGS)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _sweep(results: Path, name: str, seeds: int) -> None:
    subprocess.run(
        [sys.executable, "-m", "refcla.run.sweep", f"validation/sweeps/{name}.toml"]
        + ["--out", str(results / name), "--seeds", str(seeds), "--jobs", "1", "--no-progress"]
        + ARGS.split(),
        cwd=ROOT,
        env=_env(results),
        check=True,
        capture_output=True,
    )


def _seeds_in_spec(folder: Path) -> int:
    return max(len(g["seed"]) for g in json.loads((folder / "spec.json").read_text())["grid"])


def test_the_campaign_runs_seed_major_and_skips_the_rounds_already_complete(tmp_path):
    """Resumed after 4 complete seeds of Fig. 7 (IP), the loop runs rounds 1-4 of the other
    sweep only, then seeds 5-10 of both in turn; no round re-runs a finished seed (which
    would rewrite spec.json and summary.csv to fewer seeds), and every run ends finished."""
    results = tmp_path / "results"
    _sweep(results, "v1_fig7_ip", 4)
    assert _seeds_in_spec(results / "v1_fig7_ip") == 4

    done = subprocess.run(
        ["bash", str(SCRIPT), "1", "v1_fig7_ip", "v1_buffer_idp"],
        cwd=tmp_path,  # the script finds the repository from its own path
        env=_env(results),
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [m.groups() for m in LINE.finditer(done.stdout + done.stderr)]
    names = [Path(folder).name for folder, *_ in lines]
    assert names == ["v1_buffer_idp"] * 4 + ["v1_fig7_ip", "v1_buffer_idp"] * 6
    previous: dict[str, int] = {}
    for folder, runs, already, now in lines:
        runs, already, now = int(runs), int(already), int(now)
        assert now > 0 and already + now == runs, (folder, runs, already, now)
        # each round finds exactly the runs of the rounds before it
        assert already == previous.get(folder, 16 * 4 if folder.endswith("fig7_ip") else 0)
        previous[folder] = runs
    for name in ("v1_fig7_ip", "v1_buffer_idp"):
        assert _seeds_in_spec(results / name) == 10
        finished = list((results / name / "runs").glob("*/summary.json"))
        assert len(finished) == previous[str(results / name)]

    # Run again when everything is complete: no sweep runs, nothing is rewritten.
    before = {p: p.stat().st_mtime_ns for p in results.rglob("spec.json")}
    again = subprocess.run(
        ["bash", str(SCRIPT), "1", "v1_fig7_ip", "v1_buffer_idp"],
        cwd=tmp_path,
        env=_env(results),
        capture_output=True,
        text=True,
    )
    assert again.returncode == 0, again.stderr[-2000:]
    assert not LINE.search(again.stdout + again.stderr)
    assert {p: p.stat().st_mtime_ns for p in results.rglob("spec.json")} == before


def test_with_refcla_commit_each_round_is_committed_and_the_tree_left_clean(tmp_path):
    """REFCLA_COMMIT=1, in a clone of its own: one commit per sweep and round, holding
    only that sweep's folder, named by the seeds it completes; other changes in the tree
    stay uncommitted."""
    if shutil.which("git") is None:
        pytest.skip("needs git")
    repo = tmp_path / "clone"
    (repo / "validation" / "sweeps").mkdir(parents=True)
    shutil.copy(SCRIPT, repo / "validation" / SCRIPT.name)
    for name in ("v1_fig7_ip", "v1_buffer_idp"):  # 3 seeds each, to keep the test short
        text = (ROOT / "validation" / "sweeps" / f"{name}.toml").read_text()
        assert "\nseeds = 10\n" in text
        spec = repo / "validation" / "sweeps" / f"{name}.toml"
        spec.write_text(text.replace("\nseeds = 10\n", "\nseeds = 3\n"))
    (repo / "notes.txt").write_text("work in progress\n")
    env = _env(repo / "validation" / "results")
    env.pop("REFCLA_RESULTS")  # the script's default folder, inside the clone
    env.update(REFCLA_COMMIT="1", GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@example.org")
    env.update(GIT_COMMITTER_NAME="t", GIT_COMMITTER_EMAIL="t@example.org")

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=repo, env=env, check=True, capture_output=True, text=True
        ).stdout

    git("init", "-q")
    git("add", "validation")
    git("commit", "-q", "-m", "start")
    done = subprocess.run(
        ["bash", str(repo / "validation" / SCRIPT.name), "1", "v1_fig7_ip", "v1_buffer_idp"],
        cwd=repo,
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    subjects = git("log", "--format=%s").splitlines()[::-1][1:]
    rounds = ["seed 0", "seeds 0-1", "seeds 0-2"]
    assert subjects == [
        f"validation: protocol v1 {name}, finished runs ({r})"
        for r in rounds
        for name in ("v1_fig7_ip", "v1_buffer_idp")
    ]
    for rev in ("HEAD~1", "HEAD"):  # each commit touches its own sweep's folder only
        touched = git("show", "--name-only", "--format=", rev).split()
        assert touched and len({Path(p).parts[2] for p in touched}) == 1
    assert git("status", "--porcelain").splitlines() == ["?? notes.txt"]
