"""Bad input to the sweep runner, its spec files and ``refcla memory``.

Every case asserts the exact error class (API) or exit code (command line), a one-line
message that names the file or the argument, and that nothing on disk changed: the
whole temporary folder (the working directory of the command) is compared byte for byte
before and after.
"""

from __future__ import annotations

import fcntl
import json
import os
import sys
from pathlib import Path

import pytest

from refcla.cli import main
from refcla.replay import memory
from refcla.run import sweep

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # validation.synthetic_run
SYNTHETIC = "validation.synthetic_run:synthetic_run"
IDP = "inverted_double_pendulum"


def _spec(**extra: object) -> dict:
    spec = {
        "name": "bad",
        "run": SYNTHETIC,
        "seeds": 1,
        "config": {"steps": 300},
        "grid": [{"scheme": "per", "capacity": [100, 200]}],
    }
    spec.update(extra)
    return spec


def _snapshot(folder: Path) -> dict:
    snap = {}
    for p in sorted(folder.rglob("*")):
        st = p.lstat()
        snap[str(p.relative_to(folder))] = (
            p.read_bytes() if p.is_file() else None,
            st.st_mode,
            st.st_mtime_ns if p.is_file() else None,
        )
    return snap


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A working directory with a good spec (``good.json``) and a regular file ``afile``."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "good.json").write_text(json.dumps(_spec()))
    (tmp_path / "afile").write_text("not a folder\n")
    return tmp_path


def _cli_fails(work: Path, capsys, argv: list[str], code: int, *needles: str) -> str:
    capsys.readouterr()
    before = _snapshot(work)
    assert main(argv) == code
    err = capsys.readouterr().err
    assert _snapshot(work) == before
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def _argparse_fails(work: Path, capsys, argv: list[str], *needles: str) -> None:
    """A usage error: exit code 2 (returned, or raised by argparse as SystemExit)."""
    capsys.readouterr()
    before = _snapshot(work)
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert _snapshot(work) == before
    for needle in needles:
        assert needle in last, (needle, last)


# --------------------------------------------------------------------------- spec files

SPEC_FILES = {
    "malformed-toml": ("s.toml", b'name = "x"\n[[grid]\nscheme = "per"\n', ["s.toml", "line"]),
    "malformed-json": ("s.json", b'{"grid": [}', ["s.json", "line"]),
    "not-utf8": ("s.json", b'{"name": "\xff\xfe"}', ["s.json", "UTF-8"]),
    "top-level-list": ("s.json", b"[1, 2]", ["s.json", "top level"]),
    "unknown-key": ("s.json", json.dumps(_spec(colour="red")).encode(), ["s.json", "colour"]),
    "unknown-grid-key": (
        "s.json",
        json.dumps(_spec(grid=[{"scheme": "per", "stepz": 3}])).encode(),
        ["s.json", "stepz"],
    ),
    "seeds-negative": ("s.json", json.dumps(_spec(seeds=[0, -1])).encode(), ["s.json", "seeds"]),
    "seeds-strings": ("s.json", json.dumps(_spec(seeds=["a"])).encode(), ["s.json", "seeds"]),
    "seeds-float": ("s.json", json.dumps(_spec(seeds=2.5)).encode(), ["s.json", "seeds"]),
    "no-grid": ("s.json", json.dumps(_spec(grid=[])).encode(), ["s.json", "grid"]),
    "phi-out-of-range": (
        "s.json",
        json.dumps(_spec(grid=[{"scheme": "per+cla", "phi": 0.0}])).encode(),
        ["s.json", "phi"],
    ),
    "axis-in-config": (
        "s.json",
        json.dumps(_spec(config={"seed": 3})).encode(),
        ["s.json", "seed"],
    ),
    "bad-suffix": ("s.yaml", b"name: x\n", ["s.yaml", ".toml or .json"]),
}


@pytest.mark.parametrize("case", list(SPEC_FILES))
def test_bad_spec_file_is_one_line_naming_the_file(work, capsys, case):
    if case == "malformed-toml":
        pytest.importorskip("tomllib")
    name, data, needles = SPEC_FILES[case]
    (work / name).write_bytes(data)
    _cli_fails(work, capsys, ["sweep", name, "--out", "res", "--no-progress"], 2, *needles)


def test_spec_path_that_is_a_directory(work, capsys):
    (work / "dir.json").mkdir()
    _cli_fails(work, capsys, ["sweep", "dir.json", "--out", "res"], 2, "dir.json", "folder")
    with pytest.raises(ValueError, match="dir.json"):
        sweep.load_spec(work / "dir.json")


def test_spec_path_that_does_not_exist(work, capsys):
    _cli_fails(work, capsys, ["sweep", "nope.json", "--out", "res"], 2, "nope.json")
    with pytest.raises(FileNotFoundError, match="nope.json"):
        sweep.load_spec(work / "nope.json")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_spec_file_without_read_permission(work, capsys):
    path = work / "secret.json"
    path.write_text(json.dumps(_spec()))
    path.chmod(0)
    _cli_fails(work, capsys, ["sweep", "secret.json", "--out", "res"], 2, "secret.json")


def test_malformed_spec_through_the_api_is_a_valueerror_naming_the_file(work):
    (work / "s.json").write_text("{")
    with pytest.raises(ValueError, match="s.json"):
        sweep.load_spec(work / "s.json")
    with pytest.raises(TypeError, match="dict"):
        sweep.resolve_spec(["not", "a", "spec"])


# --------------------------------------------------------------------------- runner arguments


@pytest.mark.parametrize(
    "extra, needles",
    [
        (["--jobs", "-1"], ["jobs", "-1"]),
        (["--jobs", "0"], ["jobs", "0"]),
        (["--retries", "-1"], ["retries"]),
        (["--seeds", "0"], ["--seeds"]),
        (["--set", "seed=3"], ["seed"]),
        (["--set", "oops"], ["--set", "oops"]),
        (["--run", "no_such_module_xyz:f"], ["no_such_module_xyz:f"]),
        (["--run", "refcla.run.sweep:no_such_function"], ["refcla.run.sweep:no_such_function"]),
    ],
    ids=["jobs-negative", "jobs-zero", "retries", "seeds", "axis-set", "set-form", "run", "fn"],
)
def test_bad_runner_arguments_write_nothing(work, capsys, extra, needles):
    argv = ["sweep", "good.json", "--out", "res", "--no-progress", *extra]
    _cli_fails(work, capsys, argv, 2, *needles)


def test_jobs_must_be_an_int_in_the_api(work):
    spec = sweep.resolve_spec(_spec())
    for jobs in (True, 1.5, -2):
        with pytest.raises(ValueError, match="jobs"):
            sweep.run_sweep(spec, work / "res", jobs=jobs, progress=False)
    with pytest.raises(ValueError, match="backend"):
        sweep.run_sweep(spec, work / "res", backend="slurm", progress=False)
    assert not (work / "res").exists()


def test_out_under_a_regular_file(work, capsys):
    _cli_fails(work, capsys, ["sweep", "good.json", "--out", "afile/res"], 2, "afile/res")
    _cli_fails(work, capsys, ["sweep", "good.json", "--out", "afile/a/b"], 2, "afile/a/b")
    with pytest.raises(ValueError, match="not a folder"):
        sweep.run_sweep(sweep.resolve_spec(_spec()), work / "afile" / "x", progress=False)


def test_out_is_a_regular_file(work, capsys):
    _cli_fails(work, capsys, ["sweep", "good.json", "--out", "afile"], 2, "afile")


def test_collect_without_results(work, capsys):
    _cli_fails(work, capsys, ["sweep", "good.json", "--out", "res", "--collect"], 2, "spec.json")


def test_locked_run_folder_is_reported_and_left_alone(work, capsys):
    spec = sweep.resolve_spec(_spec())
    locked = sweep.expand(spec)[0]
    rdir = work / "res" / "runs" / locked.run_id
    rdir.mkdir(parents=True)
    (rdir / "config.json").write_text("{}")
    fd = os.open(rdir / ".lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, b"4242\n")
        before = _snapshot(rdir)
        capsys.readouterr()
        code = main(["sweep", "good.json", "--out", "res", "--no-progress"])
        assert _snapshot(rdir) == before
        with pytest.raises(sweep.RunLockedError, match="4242"):
            with sweep.run_lock(rdir):
                pass
    finally:
        os.close(fd)
    assert code == 1
    captured = capsys.readouterr()
    (line,) = [x for x in captured.err.splitlines() if locked.run_id in x]
    assert "locked by pid 4242" in line and str(Path("res") / "runs" / locked.run_id) in line
    assert f"FAILED {locked.run_id}: run folder" in captured.out


# --------------------------------------------------------------------------- refcla memory


@pytest.mark.parametrize(
    "extra, needles",
    [
        (["--capacity", "0"], ["capacity", "0"]),
        (["--capacity", "-5"], ["capacity", "-5"]),
        (["--segments", "0"], ["n_segments", "0"]),
        (["--segments", "-3"], ["n_segments"]),
    ],
    ids=["capacity-0", "capacity-negative", "segments-0", "segments-negative"],
)
def test_memory_out_of_range(work, capsys, extra, needles):
    _cli_fails(work, capsys, ["memory", *extra], 2, "refcla memory: error:", *needles)


@pytest.mark.parametrize(
    "extra, needles",
    [
        (["--segments", "2.5"], ["--segments", "2.5"]),
        (["--capacity", "1e3"], ["--capacity", "1e3"]),
        (["--capacity", "ten"], ["--capacity", "ten"]),
        (["--scheme", "dqn"], ["--scheme", "dqn"]),
    ],
    ids=["segments-float", "capacity-float", "capacity-word", "scheme"],
)
def test_memory_argument_types(work, capsys, extra, needles):
    _argparse_fails(work, capsys, ["memory", *extra], *needles)


@pytest.mark.parametrize(
    "kwargs, exc, word",
    [
        (dict(capacity=0), ValueError, "capacity"),
        (dict(capacity=-1), ValueError, "capacity"),
        (dict(capacity="10"), TypeError, "capacity"),
        (dict(capacity=1.5), TypeError, "capacity"),
        (dict(n_segments=2.5), TypeError, "n_segments"),
        (dict(n_segments=None), TypeError, "n_segments"),
        (dict(phi=float("nan")), ValueError, "phi"),
        (dict(phi=1.5), ValueError, "phi"),
        (dict(task="cartpole"), ValueError, "task"),
        (dict(scheme=None), TypeError, r"scheme must be one of \[.*\], got NoneType"),
        (dict(dtype="int64"), ValueError, "dtype"),
        (dict(dtype=object()), TypeError, "dtype"),
    ],
)
def test_memory_report_rejects_by_name(kwargs, exc, word):
    args = dict(task=IDP, scheme="per+cla", capacity=669, n_segments=16) | kwargs
    with pytest.raises(exc, match=word) as info:
        memory.memory_report(**args)
    assert len(str(info.value).splitlines()) == 1
