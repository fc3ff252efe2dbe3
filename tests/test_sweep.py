"""The sweep runner: spec checking, grid expansion, resumption, retries, tables, backends.

The runs here use ``validation.synthetic_run`` (or small run functions defined below),
which write the files of a training run in milliseconds, so these tests exercise the
runner, not the training loop.
"""

from __future__ import annotations

import copy
import csv
import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from refcla.run import sweep

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the repository root: validation.synthetic_run (spawn inherits)
from validation.synthetic_run import synthetic_run  # noqa: E402

SYNTHETIC = "validation.synthetic_run:synthetic_run"


def _spec(**extra) -> dict:
    spec = {
        "name": "t",
        "run": SYNTHETIC,
        "seeds": 2,
        "config": {"steps": 300},
        "grid": [{"scheme": ["per", "per+cla"], "capacity": [100, 200], "phi": [1.0, 0.5]}],
    }
    spec.update(extra)
    return spec


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# Run functions for the process pool: module-level, so that spawn workers import them.


def fail_first_attempt(config: dict, out: str) -> dict:
    """Raise on the first attempt of each run (a marker file remembers), then succeed."""
    marker = Path(out, "attempted")
    if not marker.exists():
        marker.write_text("1")
        raise RuntimeError("first attempt fails on purpose")
    return synthetic_run(config, out)


def always_fail(config: dict, out: str) -> dict:
    raise RuntimeError("this run always fails")


def die_first_attempt(config: dict, out: str) -> dict:
    """Kill the worker process on the first attempt: the pool breaks."""
    marker = Path(out, "attempted")
    if not marker.exists():
        marker.write_text("1")
        os._exit(17)
    return synthetic_run(config, out)


def report_environment(config: dict, out: str) -> dict:
    """Record the BLAS thread variables the worker started with."""
    summary = synthetic_run(config, out)
    summary["env"] = {k: os.environ.get(k) for k in sweep.BLAS_ENV}
    summary["numpy_loaded_before_run"] = "numpy" in sys.modules
    Path(out, "summary.json").write_text(json.dumps(summary))
    return summary


# --------------------------------------------------------------------------- spec


def test_expand_is_the_grid_product_with_phi_collapsed_for_non_cla():
    runs = sweep.expand(sweep.resolve_spec(_spec()))
    # per: 2 capacities x 2 seeds (phi irrelevant); per+cla: 2 x 2 phis x 2 seeds.
    assert len(runs) == 4 + 8
    assert len({r.run_id for r in runs}) == len(runs)
    assert all(r.config["phi"] == 1.0 for r in runs if r.config["scheme"] == "per")
    assert {r.config["phi"] for r in runs if r.config["scheme"] == "per+cla"} == {1.0, 0.5}
    assert all(r.config["steps"] == 300 for r in runs)


def test_run_id_is_stable_and_changes_with_any_config_field():
    a = {"task": "inverted_pendulum", "scheme": "per", "capacity": 10, "phi": 1.0, "seed": 3}
    assert sweep.run_id(a) == sweep.run_id(dict(a))
    assert sweep.run_id(a).startswith("ip-per-N10-phi1-s3-")
    assert sweep.run_id(a) != sweep.run_id(dict(a, steps=5))
    assert sweep.run_id(a) != sweep.run_id(a, run=SYNTHETIC)


def test_full_seeds_and_set_override_the_spec():
    spec = _spec(full={"seeds": 5, "config": {"steps": 900}})
    small = sweep.resolve_spec(spec)
    big = sweep.resolve_spec(spec, full=True)
    assert small["grid"][0]["seed"] == [0, 1]
    assert big["grid"][0]["seed"] == [0, 1, 2, 3, 4]
    assert big["config"]["steps"] == 900
    three = sweep.resolve_spec(spec, full=True, seeds=3, overrides={"warmup": 7})
    assert three["grid"][0]["seed"] == [0, 1, 2]
    assert three["config"] == {"steps": 900, "warmup": 7}


def test_grid_config_and_label_reach_the_runs():
    spec = _spec(grid=[{"label": "A", "scheme": "per", "capacity": 50, "config": {"x": 1}}])
    (r, _) = sweep.expand(sweep.resolve_spec(spec))
    assert r.label == "A"
    assert r.config["x"] == 1 and r.config["steps"] == 300


@pytest.mark.parametrize(
    "change, word",
    [
        ({"colour": 1}, "colour"),
        ({"seeds": 0}, "seeds"),
        ({"seeds": [1, 1]}, "seeds"),
        ({"grid": []}, "grid"),
        ({"grid": [{"phi": 0.0}]}, "phi"),
        ({"grid": [{"phi": 1.5}]}, "phi"),
        ({"grid": [{"capacity": 0}]}, "capacity"),
        ({"grid": [{"capacity": "equal:x"}]}, "capacity"),
        ({"grid": [{"stepz": 3}]}, "stepz"),
        ({"config": {"seed": 1}}, "seed"),
        ({"run": "no_colon"}, "run"),
        ({"name": "../up"}, "name"),
        ({"keep_checkpoints": "yes"}, "keep_checkpoints"),
    ],
)
def test_bad_specs_are_rejected_by_name_and_left_unchanged(change, word):
    spec = _spec(**change)
    before = copy.deepcopy(spec)
    with pytest.raises(ValueError, match=word):
        sweep.resolve_spec(spec)
    assert spec == before


def test_toml_and_json_specs_read_alike(tmp_path):
    pytest.importorskip("tomllib")
    (tmp_path / "a.toml").write_text(
        'run = "refcla.run.sweep:synthetic_run"\nseeds = 2\n[config]\nsteps = 300\n'
        '[[grid]]\nscheme = ["per", "per+cla"]\ncapacity = [100, 200]\nphi = [1.0, 0.5]\n'
    )
    spec = _spec()
    del spec["name"]
    (tmp_path / "a.json").write_text(json.dumps(spec))
    a = sweep.resolve_spec(sweep.load_spec(tmp_path / "a.toml"))
    b = sweep.resolve_spec(sweep.load_spec(tmp_path / "a.json"))
    assert a == b and a["name"] == "a"
    with pytest.raises(ValueError, match="toml or .json"):
        sweep.load_spec(tmp_path / "a.yaml")


def test_committed_specs_resolve_and_expand():
    folder = Path(__file__).resolve().parents[1] / "validation" / "sweeps"
    specs = sorted(folder.glob("*.toml"))
    if not specs:
        pytest.skip("no committed sweep specs")
    pytest.importorskip("tomllib")
    for path in specs:
        for full in (False, True):
            runs = sweep.expand(sweep.resolve_spec(sweep.load_spec(path), full=full))
            assert runs, path.name


# --------------------------------------------------------------------------- running


def test_sweep_runs_every_point_and_writes_tidy_tables(tmp_path):
    spec = sweep.resolve_spec(_spec())
    report = sweep.run_sweep(spec, tmp_path, jobs=2, progress=False)
    assert report.ok and len(report.completed) == 12 and not report.skipped
    summary = _rows(tmp_path / "summary.csv")
    assert [r["run_id"] for r in summary] == [r.run_id for r in report.runs]
    assert {r["status"] for r in summary} == {"done"}
    episodes = _rows(tmp_path / "episodes.csv")
    expected = sum(int(r["episodes"]) for r in summary)
    assert len(episodes) == expected
    assert list(episodes[0]) == [
        *("run_id", "label", "task", "scheme", "capacity", "phi", "seed"),
        *("episode", "step", "return", "length"),
    ]
    # Each run's own rows are its episodes.csv, in order.
    first = report.runs[0].run_id
    own = _rows(tmp_path / "runs" / first / "episodes.csv")
    mine = [r for r in episodes if r["run_id"] == first]
    assert [r["return"] for r in mine] == [r["return"] for r in own]
    assert len(_rows(tmp_path / "eval.csv")) > 0
    assert json.loads((tmp_path / "spec.json").read_text())["name"] == "t"


def test_finished_runs_are_skipped_on_restart(tmp_path):
    spec = sweep.resolve_spec(_spec())
    sweep.run_sweep(spec, tmp_path, jobs=2, progress=False)
    again = sweep.run_sweep(spec, tmp_path, jobs=2, progress=False)
    assert len(again.skipped) == 12 and not again.completed
    # A truncated summary.json is not a complete run: exactly that run runs again.
    victim = again.runs[5].run_id
    (tmp_path / "runs" / victim / "summary.json").write_text('{"steps": 3')
    third = sweep.run_sweep(spec, tmp_path, jobs=1, progress=False)
    assert third.completed == [victim] and len(third.skipped) == 11


def test_a_crashed_run_is_reported_and_retried_once(tmp_path):
    spec = sweep.resolve_spec(_spec(grid=[{"scheme": "per", "capacity": 100}]))
    messages = []
    report = sweep.run_sweep(
        spec, tmp_path, jobs=2, run=fail_first_attempt, progress=False, log=messages.append
    )
    assert report.ok and sorted(report.completed) == sorted(r.run_id for r in report.runs)
    assert set(report.attempts.values()) == {2}
    assert len(messages) == 2 and all("retrying" in m for m in messages)
    assert not any((tmp_path / "runs" / r.run_id / "error.txt").exists() for r in report.runs)


def test_a_run_failing_twice_is_given_up_and_marked(tmp_path):
    spec = sweep.resolve_spec(_spec(seeds=1, grid=[{"scheme": "per", "capacity": 100}]))
    messages = []
    report = sweep.run_sweep(
        spec, tmp_path, jobs=1, run=always_fail, progress=False, log=messages.append
    )
    (rid,) = report.failed
    assert not report.ok and report.attempts[rid] == 2
    assert "always fails" in (tmp_path / "runs" / rid / "error.txt").read_text()
    assert "giving up" in messages[-1] and "FAILED" in report.text()
    (row,) = _rows(tmp_path / "summary.csv")
    assert row["status"] == "failed" and row["attempts"] == "2"
    assert sweep.run_sweep(spec, tmp_path, jobs=1, run=always_fail, progress=False, retries=0)


def test_a_dead_worker_process_is_retried(tmp_path):
    spec = sweep.resolve_spec(_spec(seeds=1, grid=[{"scheme": "per", "capacity": 100}]))
    report = sweep.run_sweep(
        spec, tmp_path, jobs=1, run=die_first_attempt, progress=False, log=lambda m: None
    )
    assert report.ok and list(report.attempts.values()) == [2]


def test_workers_start_with_one_blas_thread(tmp_path, monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "7")
    spec = sweep.resolve_spec(_spec(seeds=1, grid=[{"scheme": "per", "capacity": 100}]))
    report = sweep.run_sweep(spec, tmp_path, jobs=1, run=report_environment, progress=False)
    (r,) = report.runs
    summary = json.loads((tmp_path / "runs" / r.run_id / "summary.json").read_text())
    assert summary["env"] == sweep.BLAS_ENV
    assert os.environ["OPENBLAS_NUM_THREADS"] == "7"  # the parent's value is restored


def test_bad_runner_arguments_are_rejected(tmp_path):
    spec = sweep.resolve_spec(_spec())
    for kwargs, word in (({"jobs": 0}, "jobs"), ({"backend": "mpi"}, "backend")):
        with pytest.raises(ValueError, match=word):
            sweep.run_sweep(spec, tmp_path, progress=False, **kwargs)
    with pytest.raises(ValueError, match="retries"):
        sweep.run_sweep(spec, tmp_path, progress=False, retries=-1)
    assert not (tmp_path / "runs").exists()


def test_ray_backend_matches_the_local_pool(tmp_path):
    ray = pytest.importorskip("ray")
    spec = sweep.resolve_spec(_spec(seeds=1))
    local = sweep.run_sweep(spec, tmp_path / "local", jobs=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = sweep.run_sweep(spec, tmp_path / "ray", backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert local.ok and remote.ok and len(remote.completed) == len(local.completed)
    for name in ("summary.csv", "episodes.csv", "eval.csv"):
        assert (tmp_path / "local" / name).read_text() == (tmp_path / "ray" / name).read_text()
    rid = remote.runs[0].run_id
    assert (tmp_path / "ray" / "runs" / rid / "lifetimes.npz").exists()


# --------------------------------------------------------------------------- command line


def test_parser_building_imports_nothing_heavy():
    code = (
        "import argparse, sys; from refcla.run.sweep import add_sweep_parser;"
        "p = argparse.ArgumentParser(); add_sweep_parser(p.add_subparsers()); p.format_help();"
        "print(','.join(m for m in ('numpy', 'numba', 'mujoco', 'tqdm') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_command_line_dry_run_run_and_collect(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(_spec(seeds=1)))
    out = tmp_path / "res"
    args = [str(path), "--out", str(out), "--no-progress"]
    assert sweep.main([*args, "--dry-run"]) == 0
    assert "6 runs, 0 complete" in capsys.readouterr().out
    assert sweep.main([*args, "--jobs", "2"]) == 0
    assert "6 completed now" in capsys.readouterr().out
    (out / "summary.csv").unlink()
    assert sweep.main([*args, "--collect"]) == 0
    assert len(_rows(out / "summary.csv")) == 6
    assert sweep.main([*args, "--set", "oops"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err


# --------------------------------------------------------------------------- processes and locks


def _children(pid: int) -> list[int]:
    """All descendants of ``pid``, read from /proc."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rpartition(")")[2].split()[1])
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        found += kids
        todo += kids
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has exited (an init may not reap it)


def _slow_sweep(tmp_path: Path, runs: int, sleep: float) -> tuple[Path, Path]:
    spec = _spec(
        seeds=1,
        config={"steps": 300, "synthetic_sleep": sleep},
        grid=[{"scheme": "per", "capacity": [100 * (i + 1) for i in range(runs)]}],
    )
    path = tmp_path / "slow.json"
    path.write_text(json.dumps(spec))
    return path, tmp_path / "res"


def _start_sweep(path: Path, out: Path) -> subprocess.Popen:
    args = [sys.executable, "-m", "refcla", "sweep", str(path), "--out", str(out)]
    args += ["--jobs", "1", "--retries", "0", "--no-progress"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), *sys.path]))
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 120
    while not list(out.glob("runs/*/config.json")):  # the first run has started
        if proc.poll() is not None:
            raise AssertionError(proc.stderr.read().decode())
        assert time.monotonic() < deadline, "the sweep did not start a run"
        time.sleep(0.05)
    return proc


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_killing_the_sweep_parent_kills_its_workers(tmp_path):
    """An orphaned worker must not train on and start the next queued run."""
    path, out = _slow_sweep(tmp_path, runs=3, sleep=4.0)
    proc = _start_sweep(path, out)
    family = _children(proc.pid)
    try:
        assert family, "no worker process found"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 5
        while any(_alive(p) for p in family) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert [p for p in family if _alive(p)] == []
        time.sleep(5)  # longer than one run: an orphan would finish it and start the next
        assert len(list(out.glob("runs/*/config.json"))) == 1
        assert list(out.glob("runs/*/summary.json")) == []
    finally:
        for p in family:
            if _alive(p):
                os.kill(p, signal.SIGKILL)


def test_a_worker_whose_parent_is_gone_exits(tmp_path):
    """The portable watchdog: a parent pid that is not ours makes the worker exit."""
    code = (
        "import os, time; from refcla import sweep;"
        "sweep._die_with_parent(os.getppid() + 10**6, poll_s=0.05); time.sleep(30)"
    )
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], timeout=60, capture_output=True, text=True)
    assert time.monotonic() - start < 30
    assert done.returncode == 1 and "parent process" in done.stderr and "gone" in done.stderr


def _hold_lock(folder: Path) -> int:
    """Take the run-folder lock the way another writer would; return its fd."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, f"{os.getpid()}\n".encode())
    return fd


def _snapshot(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None
        for p in sorted(folder.rglob("*"))
    }


def test_a_locked_run_folder_fails_that_run_and_is_left_alone(tmp_path):
    spec = sweep.resolve_spec(_spec(seeds=1, grid=[{"scheme": "per", "capacity": [100, 200]}]))
    locked, free = sweep.expand(spec)
    rdir = tmp_path / "runs" / locked.run_id
    fd = _hold_lock(rdir)
    try:
        (rdir / "checkpoint.npz").write_bytes(b"someone else's")
        (rdir / "error.txt").write_text("theirs")
        before = _snapshot(rdir)
        messages = []
        report = sweep.run_sweep(spec, tmp_path, jobs=1, progress=False, log=messages.append)
        assert _snapshot(rdir) == before
    finally:
        os.close(fd)
    assert report.completed == [free.run_id]
    assert list(report.failed) == [locked.run_id]
    err = report.failed[locked.run_id]
    assert str(rdir) in err and f"locked by pid {os.getpid()}" in err
    assert len(err.splitlines()) == 1
    assert report.attempts[locked.run_id] == 1  # a locked folder is not retried
    assert any("locked by pid" in m for m in messages)


def test_train_run_refuses_a_locked_folder(tmp_path):
    rdir = tmp_path / "run"
    fd = _hold_lock(rdir)
    try:
        before = _snapshot(rdir)
        with pytest.raises(sweep.RunLockedError, match=f"locked by pid {os.getpid()}"):
            sweep.train_run({"steps": 300}, rdir)
        with pytest.raises(sweep.RunLockedError, match=str(rdir)):
            with sweep.run_lock(rdir):
                pass
        assert _snapshot(rdir) == before
    finally:
        os.close(fd)
    with sweep.run_lock(rdir):  # free again; re-entrant within one process
        with sweep.run_lock(rdir):
            assert (rdir / ".lock").read_text().strip() == str(os.getpid())


def test_a_second_sweep_on_a_running_folder_does_not_write_into_it(tmp_path):
    """Two processes: sweep A trains into a run folder while sweep B starts on the same."""
    path, out = _slow_sweep(tmp_path, runs=1, sleep=3.0)
    proc = _start_sweep(path, out)
    try:
        (rdir,) = [p.parent for p in out.glob("runs/*/config.json")]
        spec = sweep.resolve_spec(sweep.load_spec(path))
        report = sweep.run_sweep(spec, out, jobs=1, progress=False, log=lambda m: None)
        assert list(report.failed) == [rdir.name]
        assert f"locked by pid {proc.pid}" not in report.failed[rdir.name]  # the worker's
        assert "locked by pid" in report.failed[rdir.name]
        assert not (rdir / "error.txt").exists()
        assert proc.wait(timeout=60) == 0  # A finishes its run undisturbed
    finally:
        if proc.poll() is None:
            proc.kill()
    assert sweep.is_complete(rdir)


# --------------------------------------------------------------------------- figure scripts


def test_figure_scripts_run_on_synthetic_sweep_results(tmp_path):
    """Figs. 4-7 and the protocol v1 claims read sweep folders; here the committed specs
    run with synthetic_run (v1 specs with 3 seeds and 6,000 steps)."""
    pytest.importorskip("matplotlib")
    pytest.importorskip("scipy")
    pytest.importorskip("tomllib")
    root = Path(__file__).resolve().parents[1] / "validation"
    results, figures = tmp_path / "results", tmp_path / "figures"
    names = ("fig4_swap", "fig5_lifetime", "v1_fig6_ip", "v1_fig7_ip", "v1_buffer_idp")
    for name in (*names, "v1_ip_sensitivity"):
        spec = sweep.resolve_spec(
            dict(sweep.load_spec(root / "sweeps" / f"{name}.toml"), run=SYNTHETIC),
            seeds=2 if name.startswith("fig") else 3,
            overrides=None if name.startswith("fig") else {"steps": 6000},
        )
        assert sweep.run_sweep(spec, results / name, jobs=2, progress=False).ok
    env = dict(os.environ, REFCLA_RESULTS=str(results), REFCLA_FIGURES=str(figures))
    env["MPLBACKEND"] = "Agg"
    outputs = {
        "fig4_swap_cause": ("fig4_swap_cause.png", "fig4_swap_cause.csv"),
        "fig5_lifetime": ("fig5_lifetime.png", "fig5_lifetime.csv"),
        "fig6_learning": ("fig6_v1_learning.png", "fig6_v1_comparisons.csv"),
        "fig7_buffer_size": ("fig7_v1_buffer_size.png", "fig7_v1_comparisons.csv"),
        "claims_buffer": ("claims_v1_buffer.png", "claims_v1_stale.csv"),
        "ip_sensitivity": ("ip_v1_sensitivity.png", "ip_v1_sensitivity.csv"),
    }
    for script, (png, table) in outputs.items():
        args = [] if script.startswith(("fig4", "fig5")) else ["--n-resamples", "200"]
        done = subprocess.run(
            [sys.executable, str(root / f"{script}.py"), *args],
            cwd=root,
            env=env,
            capture_output=True,
            text=True,
        )
        assert done.returncode == 0, done.stderr
        assert (figures / png).stat().st_size > 10_000
        assert (figures / table).exists()
    fig4 = _rows(figures / "fig4_swap_cause.csv")
    assert fig4[-1]["segment"] == "all" and int(fig4[-1]["records"]) > 0
    # The v1 specs keep compact folders: no aggregated series, no lifetime arrays.
    assert not (results / "v1_fig6_ip" / "episodes.csv").exists()
    assert not list((results / "v1_fig6_ip").glob("runs/*/lifetimes.npz"))


def test_a_tiny_real_training_sweep(tmp_path):
    """The default run function trains through refcla.run.train and the tables fill."""
    pytest.importorskip("mujoco")
    spec = sweep.resolve_spec(
        {
            "name": "tiny",
            "seeds": 1,
            "config": {
                "steps": 300,
                "warmup": 100,
                "batch_size": 16,
                "hidden": [16, 16],
                "eval_every": 300,
                "eval_episodes": 1,
                "checkpoint_every": 0,
            },
            "grid": [{"scheme": ["per", "per+cla"], "capacity": 100}],
        }
    )
    report = sweep.run_sweep(spec, tmp_path, jobs=2, progress=False)
    assert report.ok, report.text()
    rows = _rows(tmp_path / "summary.csv")
    assert [r["steps"] for r in rows] == ["300", "300"]
    from refcla.run.train import CHECKPOINT_NAME

    # keep_checkpoints = false: the final checkpoint goes once a run is complete.
    assert list(tmp_path.glob(f"runs/*/{CHECKPOINT_NAME}")) == []
    assert len(list(tmp_path.glob("runs/*/.lock"))) == 2
    assert sum(int(r["episodes"]) for r in rows) == len(_rows(tmp_path / "episodes.csv"))


def test_run_ids_keep_their_hashes_across_moves():
    """The run function's old and new places hash alike; committed folders keep their ids."""
    config = {"task": "inverted_pendulum", "scheme": "per", "capacity": 100, "phi": 1.0}
    config.update(seed=0, steps=300)
    assert sweep.run_id(config, SYNTHETIC) == "ip-per-N100-phi1-s0-9667ceba"
    assert sweep.run_id(config) == "ip-per-N100-phi1-s0-35957487"
    old = sweep.resolve_spec(_spec(run="refcla.run.sweep:synthetic_run"))
    assert old["run"] == SYNTHETIC


def test_the_console_script_finds_a_run_function_beside_the_specs(tmp_path):
    """``refcla sweep --run validation.synthetic_run:synthetic_run`` from the repository
    root, as validation/README.md shows it (a console script has no cwd on sys.path)."""
    import shutil
    import subprocess

    exe = shutil.which("refcla")
    if exe is None:
        pytest.skip("the refcla console script is not installed")
    spec = ROOT / "validation" / "sweeps" / "smoke.toml"
    out = tmp_path / "smoke"
    run = [exe, "sweep", str(spec), "--out", str(out), "--run", SYNTHETIC, "--no-progress"]
    done = subprocess.run(run, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (out / "summary.csv").is_file()


# --------------------------------------------------------------------------- compact results


def test_compact_options_change_no_run_id_and_default_to_keeping_everything():
    """VA1: ``lifetimes`` and ``tables`` are folder options, not run config: the ids of
    committed results stay, and a spec without them keeps what it always kept."""
    plain = sweep.resolve_spec(_spec())
    compact = sweep.resolve_spec(_spec(lifetimes="summary", tables="summary"))
    assert [r.run_id for r in sweep.expand(plain)] == [r.run_id for r in sweep.expand(compact)]
    assert (plain["lifetimes"], plain["tables"]) == ("full", "all")
    assert (compact["lifetimes"], compact["tables"]) == ("summary", "summary")


@pytest.mark.parametrize(
    ("extra", "key"),
    [({"lifetimes": "some"}, "lifetimes"), ({"tables": ["all"]}, "tables")],
)
def test_bad_compact_options_are_rejected_by_name(extra, key):
    spec = _spec(**extra)
    before = copy.deepcopy(spec)
    with pytest.raises(ValueError, match=key):
        sweep.resolve_spec(spec)
    assert spec == before


def test_lifetime_summary_keeps_the_tail_the_figures_read():
    import numpy as np

    from refcla.run.tables import lifetime_summary

    life = np.array([100] * 90 + [50, 150, 200, 250, 300, 400, 500, 800, 1200, 5000])
    s = lifetime_summary({"lifetime": life, "swaps": np.r_[np.zeros(90), np.ones(10)]}, 100)
    assert s["n"] == 100 and s["max"] == 5000.0 and s["min"] == 50.0
    assert s["fraction_equal_capacity"] == 0.9
    assert s["quantiles"]["0.99"] == pytest.approx(np.quantile(life, 0.99))
    # Bins in units of N: 50 in [0.5, 0.75), the 90 at N in [1, 1.25), 5000 = 50 N last.
    counts = dict(zip(s["bins_in_capacity"], s["bin_counts"], strict=True))
    assert counts[0.5] == 1 and counts[1.0] == 90 and counts[10.0] == 2
    assert sum(s["bin_counts"]) == 100
    assert s["fraction_swapped"] == 0.1
    json.dumps(s)  # plain JSON values
    with pytest.raises(ValueError, match="capacity"):
        lifetime_summary({"lifetime": life}, 0)


def test_compact_sweep_keeps_summaries_and_run_series_and_resumes(tmp_path):
    spec = sweep.resolve_spec(
        _spec(lifetimes="summary", tables="summary", grid=[{"scheme": "per", "capacity": 100}])
    )
    report = sweep.run_sweep(spec, tmp_path, jobs=1, progress=False)
    assert report.ok and len(report.completed) == 2
    assert (tmp_path / "summary.csv").is_file()
    assert not (tmp_path / "episodes.csv").exists() and not (tmp_path / "eval.csv").exists()
    for r in report.runs:
        rdir = tmp_path / "runs" / r.run_id
        assert not (rdir / "lifetimes.npz").exists()
        life = json.loads((rdir / "lifetimes.json").read_text())
        assert life["n"] == 200 and life["fraction_equal_capacity"] == 1.0  # 300 - 100 writes
        assert (rdir / "episodes.csv").is_file() and (rdir / "eval.csv").is_file()
    # Compacted runs are still complete: a second call skips them all.
    again = sweep.run_sweep(spec, tmp_path, jobs=1, progress=False)
    assert len(again.skipped) == 2 and not again.completed


def test_collect_compacts_a_run_finished_before_the_option_and_drops_stale_tables(tmp_path):
    full = sweep.resolve_spec(_spec(grid=[{"scheme": "per", "capacity": 100}]))
    sweep.run_sweep(full, tmp_path, jobs=1, progress=False)
    assert (tmp_path / "episodes.csv").exists()
    rid = sweep.expand(full)[0].run_id
    assert (tmp_path / "runs" / rid / "lifetimes.npz").exists()  # "full" keeps the arrays
    before = _rows(tmp_path / "summary.csv")
    paths = sweep.collect(tmp_path, tables="summary", lifetimes="none")
    assert set(paths) == {"summary"}
    assert not (tmp_path / "episodes.csv").exists()
    assert not list(tmp_path.glob("runs/*/lifetimes.npz"))
    assert not list(tmp_path.glob("runs/*/lifetimes.json"))
    after = _rows(tmp_path / "summary.csv")
    drop = "attempts"  # counted by run_sweep only, as before
    assert [{k: v for k, v in r.items() if k != drop} for r in after] == [
        {k: v for k, v in r.items() if k != drop} for r in before
    ]


def test_compact_run_leaves_a_locked_or_unfinished_run_alone(tmp_path):
    from refcla.run.tables import compact_run

    rdir = tmp_path / "r"
    synthetic_run({"scheme": "per", "capacity": 100, "steps": 300, "seed": 0}, rdir)
    (rdir / "summary.json").write_text('{"capacity": 1')  # truncated: not complete
    assert compact_run(rdir, "none") is False and (rdir / "lifetimes.npz").exists()
    (rdir / "summary.json").write_text('{"capacity": 100}')
    script = (
        "import sys, time; from refcla.run.lock import run_lock\n"
        "with run_lock(sys.argv[1]):\n    print('locked', flush=True); time.sleep(30)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", script, str(rdir)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert compact_run(rdir, "none") is False and (rdir / "lifetimes.npz").exists()
    finally:
        holder.kill()
        holder.wait()
    assert compact_run(rdir, "none") is True and not (rdir / "lifetimes.npz").exists()
    assert compact_run(rdir, "none") is False  # idempotent
    with pytest.raises(ValueError, match="lifetimes"):
        compact_run(rdir, "some")


def test_v1_specs_are_the_preregistered_protocol():
    """docs/validation.md, protocol v1: arms, seeds, lengths, evaluation, stop at target."""
    pytest.importorskip("tomllib")
    folder = Path(__file__).resolve().parents[1] / "validation" / "sweeps"

    def runs(name):
        return sweep.expand(sweep.resolve_spec(sweep.load_spec(folder / f"{name}.toml")))

    def points(rs):
        return {(r.config["scheme"], r.config["capacity"], r.config["phi"]) for r in rs}

    # v1.2 (V32): up to 150,000 / 250,000 steps, ending once solved, never before the
    # v1 window of 50,000 / 100,000 steps.
    for task, steps, window, every, n, m in (
        ("ip", 150_000, 50_000, 1000, 1000, 1102),
        ("idp", 250_000, 100_000, 2000, 669, 698),
    ):
        rs = runs(f"v1_fig6_{task}")
        assert len(rs) == 4 * 30 and {r.config["seed"] for r in rs} == set(range(30))
        assert points(rs) == {("per", 10000, 1.0), ("per", m, 1.0), ("per+cla", n, 1.0),
                              ("per+smallest", n, 1.0)}  # fmt: skip
        for r in rs:
            c = r.config
            assert (c["steps"], c["eval_every"], c["eval_episodes"]) == (steps, every, 3)
            assert c["stop_when_solved"] is True and c["min_steps"] == window
            assert c["stop_at_target"] is True and c["checkpoint_every"] > 0
            assert c["dtype"] == "float64"  # the default until float32 passes V30
    sizes = {"ip": (300, 600, 1000, 3000), "idp": (300, 669, 1200, 2000)}
    for task, steps, every in (("ip", 30_000, 1000), ("idp", 50_000, 2000)):
        rs = runs(f"v1_fig7_{task}")
        assert len(rs) == 4 * 4 * 10 and {r.config["seed"] for r in rs} == set(range(10))
        cla = {(c, p) for s, c, p in points(rs) if s == "per+cla"}
        assert cla == {(N, p) for N in sizes[task] for p in (1.0, 0.5, 0.25)}
        name = {"ip": "inverted_pendulum", "idp": "inverted_double_pendulum"}[task]
        per = {c for s, c, _ in points(rs) if s == "per"}
        assert per == {sweep.equal_memory_capacity(name, N, {}) for N in sizes[task]}
        assert {(r.config["steps"], r.config["eval_every"]) for r in rs} == {(steps, every)}
        assert all(r.config["stop_at_target"] for r in rs)
    sens = runs("v1_ip_sensitivity")
    assert len(sens) == 16 * 5 and {r.config["steps"] for r in sens} == {20_000}
    cells = {r.label.split(" | ")[0] for r in sens}
    assert cells == {"baseline", "ou_sigma=0.1", "ou_sigma=0.05", "stop_at_target=false",
                     "tanh_c=0.5", "tanh_c=2", "N=300", "N=3000",
                     "bootstrap_truncation=false"}  # fmt: skip
    buf = runs("v1_buffer_idp")
    frozen = sorted(
        {r.config.get("frozen_fraction", 0.2) for r in buf if r.config["capacity"] == 669}
    )
    assert frozen == [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]
    stale = {
        (r.config["capacity"], r.config["phi"]) for r in buf if r.config["scheme"] == "per+cla"
    }
    assert {(N, p) for N in (669, 2000, 10000) for p in (1.0, 0.5, 0.25)} <= stale
    assert {r.config["capacity"] for r in buf if r.config["scheme"] == "per"} == {698}
    assert len(buf) == 10 + 9 * 10 + 5 * 5
