"""refcla.threads: the BLAS thread limit is applied, restored and validated."""

from __future__ import annotations

import numpy as np
import pytest

from refcla.threads import blas_threads, check_threads, current_blas_threads


def test_blas_threads_limits_and_restores():
    before = current_blas_threads()
    assert before, "NumPy's BLAS should be visible to threadpoolctl"
    with blas_threads(1):
        assert set(current_blas_threads().values()) == {1}
        a = np.ones((64, 64))
        assert (a @ a)[0, 0] == 64.0
    assert current_blas_threads() == before


def test_none_leaves_blas_alone():
    before = current_blas_threads()
    with blas_threads(None):
        assert current_blas_threads() == before


@pytest.mark.parametrize(
    ("value", "error"), [(0, ValueError), (-2, ValueError), (1.0, TypeError), (True, TypeError)]
)
def test_bad_thread_counts_are_refused(value, error):
    with pytest.raises(error, match="threads must be an int >= 1 or None"):
        check_threads(value)
    with pytest.raises(error):
        with blas_threads(value):
            pass


# --------------------------------------------------------------------------- training


def _train(tmp_path, name: str, env_threads: str | None, *flags: str) -> dict:
    """A short `refcla train` in a fresh process with the given OPENBLAS_NUM_THREADS."""
    import json
    import os
    import subprocess
    import sys

    from refcla.run.train import load_checkpoint

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if env_threads is not None:
        env["OPENBLAS_NUM_THREADS"] = env_threads
    out = tmp_path / name
    cmd = [sys.executable, "-m", "refcla", "train", "--steps", "1300", "--no-progress"]
    cmd += ["--set", "eval_every=1300", "--set", "checkpoint_every=1300", "--out", str(out)]
    subprocess.run([*cmd, *flags], env=env, check=True, capture_output=True)
    payload = load_checkpoint(out / "checkpoint.npz")
    return {
        "config": json.loads((out / "config.json").read_text()),
        "episodes": (out / "episodes.csv").read_text(),
        "eval": (out / "eval.csv").read_text(),
        "agent": payload["agent"],
    }


def test_default_bits_do_not_depend_on_the_environment_threads(tmp_path):
    unset = _train(tmp_path, "unset", None)
    two = _train(tmp_path, "two", "2")
    assert unset["episodes"] == two["episodes"] and unset["eval"] == two["eval"]
    assert unset["agent"].keys() == two["agent"].keys()
    for key, value in unset["agent"].items():
        np.testing.assert_array_equal(value, two["agent"][key], err_msg=key)
    assert unset["config"]["threads"] == 1 and "notes" not in unset["config"]


def test_other_thread_counts_say_their_bits_depend_on_them(tmp_path):
    run = _train(tmp_path, "t2", None, "--threads", "2")
    assert run["config"]["threads"] == 2
    assert any("bits depend on the thread count" in n for n in run["config"]["notes"])
