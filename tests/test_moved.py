"""The 0.1 import paths keep working for one release, each with a DeprecationWarning."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

MOVED = {
    "refcla.sumtree": ("refcla.replay.sumtree", "SumTree"),
    "refcla.cla": ("refcla.replay.cla", "ClassifiedReplay"),
    "refcla.lifetime": ("refcla.replay.lifetime", "LifetimeTracker"),
    "refcla.schemes": ("refcla.replay.schemes", "make_replay"),
    "refcla.memory": ("refcla.replay.memory", "memory_report"),
    "refcla.nn": ("refcla.agent.nn", "MLP"),
    "refcla.ddpg": ("refcla.agent.ddpg", "DDPG"),
    "refcla.noise": ("refcla.agent.noise", "OrnsteinUhlenbeck"),
    "refcla.train": ("refcla.run.train", "TrainConfig"),
    "refcla.sweep": ("refcla.run.sweep", "run_sweep"),
    "refcla.conformance": ("refcla.golden.conformance", "__doc__"),
}


@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_path_warns_and_forwards(old):
    new, name = MOVED[old]
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"{old} has moved to {new}"):
        module = importlib.import_module(old)
    if name != "__doc__":
        assert getattr(module, name) is getattr(importlib.import_module(new), name)


def test_old_replay_module_names_resolve_through_the_package():
    from refcla.replay import PrioritizedReplay
    from refcla.replay.per import PrioritizedReplay as direct

    assert PrioritizedReplay is direct
    with pytest.warns(DeprecationWarning, match="refcla.replay.per.replay_sample"):
        from refcla.replay import replay_sample
    from refcla.replay.per import replay_sample as kernel

    assert replay_sample is kernel


def test_old_conformance_plugin_still_registers_the_options():
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "refcla.conformance.plugin", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "--adapter" in out.stdout


def test_python_m_refcla_sweep_still_runs():
    out = subprocess.run(
        [sys.executable, "-m", "refcla.sweep", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0 and "SPEC" in out.stdout.upper()
