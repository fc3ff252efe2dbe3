"""The command line is cheap to start and reports its version."""

import json
import shutil
import subprocess
import sys

import pytest

from refcla import __version__
from refcla.cli import EXIT_CODES, build_parser, main


def test_version_flag(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert __version__ in capsys.readouterr().out


def test_help_imports_nothing_heavy():
    code = (
        "import sys; from refcla.cli import build_parser; build_parser().format_help();"
        "heavy = [m for m in ('numpy', 'numba', 'mujoco', 'dm_control') if m in sys.modules];"
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_parser_has_subcommands():
    text = build_parser().format_help()
    assert "memory" in text


# --------------------------------------------------------------------------- refcla train
FAST = [
    "--capacity", "100", "--no-progress",
    "--set", "hidden=[8,8]", "--set", "warmup=50", "--set", "batch_size=8",
    "--set", "eval_episodes=1", "--set", "eval_every=200", "--set", "checkpoint_every=100",
]  # fmt: skip


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(["train", "--steps", "300", "--out", str(out), *FAST]) == 0
    return out


def _copy(run, tmp_path):
    dst = tmp_path / "run"
    shutil.copytree(run, dst)
    return dst


def test_help_documents_the_exit_codes():
    text = build_parser().format_help()
    for code in EXIT_CODES:
        assert f"  {code} " in text
    assert set(EXIT_CODES) == {0, 1, 2, 3, 130}


def test_train_writes_the_run_folder(finished_run):
    names = sorted(p.name for p in finished_run.iterdir() if p.name != ".lock")
    assert names == sorted(
        [
            "checkpoint.npz",
            "config.json",
            "episodes.csv",
            "eval.csv",
            "lifetimes.npz",
            "provenance.json",
            "summary.json",
        ]
    )
    assert json.loads((finished_run / "summary.json").read_text())["steps"] == 300


def test_default_folder_name_includes_the_non_default_fields(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--steps", "120", *FAST]) == 0
    assert main(["train", "--steps", "120", *FAST, "--set", "phi=0.5"]) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all(
        r.startswith("inverted_pendulum-per+cla-N100-seed0-") for r in runs
    )
    printed = capsys.readouterr().out
    assert all(f"results in runs/{r}\n" in printed for r in runs)


def test_non_empty_out_is_refused_and_overwrite_clears_run_files(tmp_path, finished_run, capsys):
    run = _copy(finished_run, tmp_path)
    (run / "diverged.txt").write_text("old\n")
    (run / "checkpoint.pkl").write_bytes(b"old pickle")
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    assert main(["train", "--steps", "120", "--out", str(run), *FAST]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(run) in err and "--overwrite" in err
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    assert main(["train", "--steps", "120", "--out", str(run), "--overwrite", *FAST]) == 0
    names = {p.name for p in run.iterdir()}
    assert "diverged.txt" not in names and "checkpoint.pkl" not in names
    assert json.loads((run / "summary.json").read_text())["steps"] == 120


def test_overwrite_keeps_files_refcla_did_not_write(tmp_path, finished_run, capsys):
    run = _copy(finished_run, tmp_path)
    (run / "notes.txt").write_text("mine\n")
    assert main(["train", "--steps", "120", "--out", str(run), "--overwrite", *FAST]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert (run / "notes.txt").read_text() == "mine\n"
    assert json.loads((run / "summary.json").read_text())["steps"] == 300


def test_resume_extends_with_more_steps(tmp_path, finished_run, capsys):
    run = _copy(finished_run, tmp_path)
    (run / "diverged.txt").write_text("stale\n")
    assert (
        main(["train", "--resume", str(run / "checkpoint.npz"), "--steps", "400", "--no-progress"])
        == 0
    )
    assert json.loads((run / "summary.json").read_text())["steps"] == 400
    assert not (run / "diverged.txt").exists()
    # Flags equal to the checkpoint's values are not changes.
    args = ["--seed", "0", "--capacity", "100", "--set", "phi=1", "--task", "inverted_pendulum"]
    assert main(["train", "--resume", str(run / "checkpoint.npz"), *args, "--no-progress"]) == 0


@pytest.mark.parametrize(
    "flags, named",
    [
        (["--seed", "5"], "--seed"),
        (["--set", "phi=0.5"], "--set phi"),
        (["--phi", "0.5"], "--phi"),
        (["--capacity", "50"], "--capacity"),
        (["--scheme", "per"], "--scheme"),
        (["--task", "inverted_double_pendulum"], "--task"),
        (["--dtype", "float32"], "--dtype"),
        (["--steps", "100"], "--steps"),
        (["--overwrite"], "--overwrite"),
    ],
)
def test_resume_refuses_flags_that_change_the_run(tmp_path, finished_run, capsys, flags, named):
    run = _copy(finished_run, tmp_path)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    assert main(["train", "--resume", str(run / "checkpoint.npz"), *flags]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_resume_refuses_a_config_file_that_changes_the_run(tmp_path, finished_run, capsys):
    run = _copy(finished_run, tmp_path)
    cfg = tmp_path / "c.json"
    cfg.write_text('{"gamma": 0.9}')
    assert main(["train", "--resume", str(run / "checkpoint.npz"), "--config", str(cfg)]) == 2
    assert f"--config {cfg}" in capsys.readouterr().err


def test_divergence_exits_3(tmp_path, capsys, monkeypatch):
    from refcla.run.train import Trainer

    original = Trainer._run_episode

    def run_episode(self, stop_at):
        step = self.env.step

        def nan_step(action):
            ts = step(action)
            return ts._replace(reward=float("nan")) if self.t >= 150 else ts

        self.env.step = nan_step
        return original(self, stop_at)

    monkeypatch.setattr(Trainer, "_run_episode", run_episode)
    out = tmp_path / "run"
    assert main(["train", "--steps", "300", "--out", str(out), *FAST]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "step 151" in err and str(out) in err
    assert (out / "diverged.txt").exists() and (out / "checkpoint.npz").exists()


def test_keyboard_interrupt_exits_130(tmp_path, capsys, monkeypatch):
    from refcla.run.train import Trainer

    def interrupted(self, out=None, progress=False):
        raise KeyboardInterrupt

    monkeypatch.setattr(Trainer, "run", interrupted)
    assert main(["train", "--steps", "300", "--out", str(tmp_path / "r"), *FAST]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_a_locked_run_folder_is_refused(tmp_path, capsys):
    from refcla.run.sweep import run_lock

    out = tmp_path / "r"
    out.mkdir()
    code = (
        "import sys, time; from refcla.run.sweep import run_lock\n"
        "with run_lock(sys.argv[1]):\n    print('locked', flush=True); time.sleep(60)\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["train", "--steps", "120", "--out", str(out), *FAST]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "locked by pid" in err and str(out) in err
        assert sorted(p.name for p in out.iterdir()) == [".lock"]
    finally:
        holder.kill()
        holder.wait()
    assert run_lock  # the same lock the sweep runner takes


def test_a_run_without_updates_prints_a_note(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["train", "--steps", "40", "--out", str(out), *FAST]) == 0
    assert "note: no network update" in capsys.readouterr().err


def test_a_closed_pipe_ends_quietly():
    """``refcla memory | head -1``: no error line when the reader goes away early."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "refcla", "memory", "--capacity", "1000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # the reader goes away before the first line
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=60)
    assert err == ""
    assert code in (0, 141)
