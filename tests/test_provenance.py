"""Provenance (decision VA9): every run folder names the versions and the platform that
trained it, one record per start or resume, so a committed result made on several
machines says which."""

from __future__ import annotations

import json

import numpy as np
import pytest

from refcla import provenance
from refcla.golden import build
from refcla.run.train import (
    CHECKPOINT_NAME,
    PROVENANCE_NAME,
    RUN_FILES,
    TrainConfig,
    Trainer,
    record_provenance,
)


def _small(**kw) -> TrainConfig:
    base = dict(
        task="inverted_pendulum",
        scheme="per+cla",
        capacity=120,
        steps=600,
        warmup=100,
        batch_size=16,
        hidden=(16, 16),
        eval_every=300,
        eval_episodes=1,
        checkpoint_every=200,
        seed=3,
    )
    base.update(kw)
    return TrainConfig.flat(**base)


class _Killed(Exception):
    pass


def test_run_provenance_is_json_and_names_versions_and_platform():
    got = provenance.run_provenance()
    assert json.loads(json.dumps(got)) == got
    assert got["platform"] == provenance.platform_fingerprint()
    versions = got["versions"]
    assert {k: versions[k] for k in provenance.library_versions()} == (
        provenance.library_versions()
    )
    assert versions["numpy"] == np.__version__
    assert versions["dm_control"] and versions["python"].count(".") == 2


def test_the_golden_builder_uses_the_same_functions():
    # one definition: the golden stamp and the run record cannot drift apart
    assert build.library_versions is provenance.library_versions
    assert build.platform_fingerprint is provenance.platform_fingerprint


def test_a_run_records_one_start_and_a_resume_appends_its_step(tmp_path, monkeypatch):
    out = tmp_path / "run"
    victim = Trainer(_small())
    original_step = victim.env.step

    def step(action):
        if victim.t >= 450:
            raise _Killed
        return original_step(action)

    victim.env.step = step
    with pytest.raises(_Killed):
        victim.run(out)
    first = json.loads((out / PROVENANCE_NAME).read_text())
    assert [s["from_step"] for s in first["starts"]] == [0]
    assert first["starts"][0]["platform"] == provenance.platform_fingerprint()

    # the resume happens "on another machine": its record is appended, the first kept
    other = {"versions": {"numpy": "0.0"}, "platform": "another machine", "byteorder": "big"}
    monkeypatch.setattr("refcla.run.train.run_provenance", lambda: dict(other))
    resumed = Trainer.resume(out / CHECKPOINT_NAME)
    resumed_from = resumed.t
    assert 0 < resumed_from < 450
    resumed.run(out)
    starts = json.loads((out / PROVENANCE_NAME).read_text())["starts"]
    assert starts == [first["starts"][0], {"from_step": resumed_from, **other}]
    assert not (out / (PROVENANCE_NAME + ".tmp")).exists()


def test_a_fresh_start_replaces_the_records_of_an_earlier_attempt(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / PROVENANCE_NAME).write_text(
        json.dumps({"starts": [{"from_step": 0, "platform": "old"}]}) + "\n"
    )
    record_provenance(out, 0)
    starts = json.loads((out / PROVENANCE_NAME).read_text())["starts"]
    assert [s["platform"] for s in starts] == [provenance.platform_fingerprint()]


@pytest.mark.parametrize("body", ["not json", "[1, 2]", '{"starts": 3}'])
def test_an_unreadable_record_is_started_again_on_resume(tmp_path, body):
    out = tmp_path / "run"
    out.mkdir()
    (out / PROVENANCE_NAME).write_text(body)
    record_provenance(out, 200)
    starts = json.loads((out / PROVENANCE_NAME).read_text())["starts"]
    assert [s["from_step"] for s in starts] == [200]


def test_overwrite_removes_the_provenance_with_the_other_run_files():
    assert PROVENANCE_NAME in RUN_FILES and PROVENANCE_NAME + ".tmp" in RUN_FILES
