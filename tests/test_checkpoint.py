"""Checkpoints without pickle: format, integrity, refusal of code, bit-identical resume."""

from __future__ import annotations

import hashlib
import io
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from refcla.agent.noise import OrnsteinUhlenbeck
from refcla.replay.beta import BetaSchedule
from refcla.replay.cla import ClassifiedReplay
from refcla.replay.lifetime import LifetimeTracker
from refcla.replay.per import PrioritizedReplay
from refcla.replay.schemes import make_replay
from refcla.run.train import (
    CHECKPOINT_NAME,
    CheckpointError,
    TrainConfig,
    Trainer,
    load_checkpoint,
    save_checkpoint,
)


def small_config(**kw) -> TrainConfig:
    base = dict(
        task="inverted_pendulum",
        scheme="per+cla",
        capacity=120,
        steps=700,
        warmup=100,
        batch_size=16,
        hidden=(16, 16),
        eval_every=350,
        eval_episodes=1,
        checkpoint_every=200,
        seed=5,
    )
    base.update(kw)
    return TrainConfig.flat(**base)


def _write_raw(path: Path, body: bytes) -> None:
    """A file in the checkpoint format around ``body`` (a valid header for any body)."""
    digest = hashlib.sha256(body).hexdigest().encode()
    path.write_bytes(b"REFCLA-CHECKPOINT-2\nsha256:" + digest + b"\n" + body)


class _Marker:
    """Unpickling this creates ``path``: the proof that code from the file ran."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


# --------------------------------------------------------------------------- the format
def test_checkpoint_name_is_npz():
    assert CHECKPOINT_NAME == "checkpoint.npz"


def test_round_trip_of_json_values_and_arrays(tmp_path):
    payload = {
        "a": 1,
        "b": [1.5, None, True, "x", {"n": 2**100}],
        "arr": np.arange(6, dtype=np.int64).reshape(2, 3),
        "nested": {"f32": np.float32(1.25), "u": np.array("héllo")},
    }
    path = tmp_path / "ck.npz"
    save_checkpoint(path, payload)
    got = load_checkpoint(path)
    assert got["a"] == 1 and got["b"] == [1.5, None, True, "x", {"n": 2**100}]
    np.testing.assert_array_equal(got["arr"], payload["arr"])
    assert got["arr"].dtype == np.int64
    assert got["nested"]["f32"].dtype == np.float32 and got["nested"]["f32"] == 1.25
    assert str(got["nested"]["u"]) == "héllo"
    assert not (tmp_path / "ck.npz.tmp").exists()


def test_file_is_a_header_and_a_plain_npz_with_json_metadata(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, {"x": np.ones(3), "t": 7})
    data = path.read_bytes()
    magic, digest_line, body = data.split(b"\n", 2)
    assert magic == b"REFCLA-CHECKPOINT-2"
    assert digest_line == b"sha256:" + hashlib.sha256(body).hexdigest().encode()
    with np.load(io.BytesIO(body), allow_pickle=False) as npz:
        meta = json.loads(npz["__meta__"].tobytes().decode())
        assert meta["format"] == "refcla.checkpoint/2"
        assert meta["payload"] == {"x": {"$array": "x"}, "t": 7}
        np.testing.assert_array_equal(npz["x"], np.ones(3))


@pytest.mark.parametrize(
    "value, match",
    [
        (object(), "not a JSON value"),
        (float("nan"), "not finite"),
        (np.array([object()], dtype=object), "object array"),
        ({1: 2}, "must be a string"),
    ],
)
def test_save_refuses_what_json_and_npz_cannot_hold(tmp_path, value, match):
    with pytest.raises((TypeError, ValueError), match=match):
        save_checkpoint(tmp_path / "ck.npz", {"v": value})
    assert not (tmp_path / "ck.npz").exists()


def test_truncated_corrupted_and_foreign_files(tmp_path):
    path = tmp_path / "ck.npz"
    save_checkpoint(path, {"x": np.arange(100.0)})
    data = path.read_bytes()
    cases = {
        "trunc": (data[:-10], "truncated or corrupted"),
        "header": (data[:30], "truncated or corrupted"),
        "empty": (b"", "not a refcla checkpoint"),
        "foreign": (b"PK\x03\x04 not ours", "not a refcla checkpoint"),
    }
    flipped = bytearray(data)
    flipped[len(flipped) // 2] ^= 0xFF
    cases["flip"] = (bytes(flipped), "sha256 mismatch")
    for name, (blob, match) in cases.items():
        p = tmp_path / f"{name}.npz"
        p.write_bytes(blob)
        with pytest.raises(CheckpointError, match=match) as info:
            load_checkpoint(p)
        assert str(p) in str(info.value)


def test_body_that_is_not_a_zip_or_lacks_metadata(tmp_path):
    p = tmp_path / "a.npz"
    _write_raw(p, b"\x93NUMPY not a zip")
    with pytest.raises(CheckpointError, match="no .npz"):
        load_checkpoint(p)
    buf = io.BytesIO()
    np.savez(buf, x=np.ones(2))
    _write_raw(p, buf.getvalue())
    with pytest.raises(CheckpointError, match="__meta__"):
        load_checkpoint(p)
    buf = io.BytesIO()
    np.savez(
        buf, __meta__=np.frombuffer(b'{"format": "refcla.checkpoint/2", "payload": NaN}', np.uint8)
    )
    _write_raw(p, buf.getvalue())
    with pytest.raises(CheckpointError, match="malformed JSON"):
        load_checkpoint(p)
    buf = io.BytesIO()
    meta = b'{"format": "refcla.checkpoint/2", "payload": {"x": {"$array": "nope"}}}'
    np.savez(buf, __meta__=np.frombuffer(meta, np.uint8))
    _write_raw(p, buf.getvalue())
    with pytest.raises(CheckpointError, match="missing array 'nope'"):
        load_checkpoint(p)


# --------------------------------------------------------------------------- code never runs
def test_old_pickle_checkpoint_is_refused_unread(tmp_path):
    marker = tmp_path / "pwned"
    body = pickle.dumps({"config": {}, "agent": _Marker(str(marker))})
    assert not marker.exists()
    # refcla 0.1 layout: magic, 8-byte length, pickle, sha256 trailer (a valid one).
    old = (
        b"REFCLA-CHECKPOINT-1\n"
        + len(body).to_bytes(8, "little")
        + body
        + hashlib.sha256(body).digest()
    )
    for name, blob in (("checkpoint.pkl", old), ("raw.pkl", body)):
        path = tmp_path / name
        path.write_bytes(blob)
        with pytest.raises(CheckpointError) as info:
            Trainer.resume(path)
        msg = str(info.value)
        assert str(path) in msg and "pickle" in msg and "refused" in msg
        assert "arbitrary code" in msg and "re-run" in msg
        assert not marker.exists()


def test_object_array_in_the_npz_is_refused_without_unpickling(tmp_path):
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    evil = np.array([_Marker(str(marker))], dtype=object)
    meta = json.dumps({"format": "refcla.checkpoint/2", "payload": {"x": {"$array": "x"}}})
    np.savez(buf, x=evil, __meta__=np.frombuffer(meta.encode(), np.uint8))
    path = tmp_path / "evil.npz"
    _write_raw(path, buf.getvalue())
    with pytest.raises(CheckpointError, match="object array") as info:
        Trainer.resume(path)
    assert str(path) in str(info.value)
    assert not marker.exists()


def test_a_pickle_inside_the_zip_entry_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("__meta__.npy", pickle.dumps(_Marker(str(marker))))
    path = tmp_path / "evil.npz"
    _write_raw(path, buf.getvalue())
    with pytest.raises(CheckpointError):
        load_checkpoint(path)
    assert not marker.exists()


# --------------------------------------------------------------------------- training states
@pytest.fixture(scope="module")
def trained_state(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    trainer = Trainer(small_config(steps=450))
    trainer.run(out)
    return out / CHECKPOINT_NAME


@pytest.mark.parametrize("key", ["t", "config", "replay", "rngs", "log", "agent", "wall"])
def test_missing_key_names_the_file_and_the_key(tmp_path, trained_state, key):
    state = load_checkpoint(trained_state)
    del state[key]
    path = tmp_path / "ck.npz"
    save_checkpoint(path, state)
    with pytest.raises(CheckpointError) as info:
        Trainer.resume(path)
    assert str(path) in str(info.value) and repr(key) in str(info.value)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda s: s.__setitem__("t", "40"), "'t' has the wrong type"),
        (lambda s: s.__setitem__("t", -1), "'t' must be >= 0"),
        (lambda s: s["config"].__setitem__("capacity", 1.5), "invalid config"),
        (lambda s: s["replay"]["per"].__setitem__("write_pointer", 10**6), "write_pointer"),
        (lambda s: s["replay"]["per"].__setitem__("size", 3), "size"),
        (lambda s: s["replay"].__setitem__("s_ptr", np.full(16, 999)), "s_ptr"),
        (lambda s: s["replay"].__setitem__("list_addr", np.zeros(120, np.int64)), "list_addr"),
        (lambda s: s["replay"]["per"]["sums"].__setitem__(1, 123.0), "trees"),
        (lambda s: s["replay"]["per"]["p"].__setitem__(0, np.nan), "finite"),
        (lambda s: s["replay"]["per"].__setitem__("obs", np.zeros((3, 3))), "'obs'"),
        (lambda s: s["replay"]["per"]["config"].__setitem__("alpha", 0.5), "alpha"),
        (lambda s: s["noise"].__setitem__("x", np.zeros(4)), "state"),
        (lambda s: s["beta"].__setitem__("n_batches", -3), "n_batches"),
        (lambda s: s["rngs"].__setitem__("sample", {"bit_generator": "MT19937"}), "MT19937|state"),
        (lambda s: s["rngs"].pop("noise"), "noise"),
        (lambda s: s.__setitem__("env_random", {"kind": "RandomState"}), "env_random"),
        (lambda s: s["log"].__setitem__("episodes", [[1, 2, "x", 4]]), "log/episodes"),
        (lambda s: s["agent"].__setitem__("actor", np.zeros(3)), "actor"),
        (lambda s: s.__setitem__("format", "refcla.run.train/1"), "training checkpoint"),
    ],
)
def test_crafted_states_are_refused_with_the_file_named(tmp_path, trained_state, edit, match):
    state = load_checkpoint(trained_state)
    edit(state)
    path = tmp_path / "ck.npz"
    save_checkpoint(path, state)
    with pytest.raises(CheckpointError, match=match) as info:
        Trainer.resume(path)
    assert str(path) in str(info.value)


def test_checkpoint_arrays_are_copies_and_hold_no_objects(trained_state):
    data = trained_state.read_bytes()
    body = data.split(b"\n", 2)[2]
    with np.load(io.BytesIO(body), allow_pickle=False) as npz:
        kinds = {npz[name].dtype.kind for name in npz.files}
    assert "O" not in kinds


class _Killed(Exception):
    pass


@pytest.mark.parametrize(
    "scheme, dtype",
    [
        ("per", "float64"),
        ("per+cla", "float64"),
        ("uniform", "float64"),
        ("per+smallest", "float64"),
        ("per+cla", "float32"),
    ],
)
def test_crash_resume_is_bit_identical_per_scheme(tmp_path, scheme, dtype):
    cfg = dict(scheme=scheme, dtype=dtype)
    if scheme == "per+smallest":
        cfg["weight_norm"] = "global"
    ref = Trainer(small_config(**cfg))
    ref.run(tmp_path / "ref")

    victim = Trainer(small_config(**cfg))
    original_step = victim.env.step

    def step(action):
        if victim.t >= 530:
            raise _Killed
        return original_step(action)

    victim.env.step = step
    with pytest.raises(_Killed):
        victim.run(tmp_path / "run")
    resumed = Trainer.resume(tmp_path / "run" / CHECKPOINT_NAME)
    assert 0 < resumed.t < 530
    resumed.run(tmp_path / "run")
    for name in ("episodes.csv", "eval.csv"):
        assert (tmp_path / "ref" / name).read_bytes() == (tmp_path / "run" / name).read_bytes()
    _assert_same_tree(ref.state(), resumed.state(), skip={"wall"})


def _assert_same_tree(a, b, skip=(), path=""):
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            if k not in skip:
                _assert_same_tree(a[k], b[k], skip, f"{path}/{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same_tree(x, y, skip, f"{path}/{i}")
    elif isinstance(a, np.ndarray | np.generic):
        b = np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, path
        np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert a == b and type(a) is type(b), path


def test_resume_can_extend_but_not_shorten(tmp_path, trained_state):
    with pytest.raises(ValueError, match="steps"):
        Trainer.resume(trained_state, steps=100)
    longer = Trainer.resume(trained_state, steps=600)
    assert longer.config.steps == 600
    summary = longer.run(tmp_path)
    assert summary["steps"] == 600


def test_state_dict_in_json_and_npz_continues_like_the_original(tmp_path):
    """The full Trainer state survives save/load and equals itself after resume."""
    trainer = Trainer(small_config(steps=300))
    trainer.run(tmp_path)
    again = Trainer.resume(tmp_path / CHECKPOINT_NAME)
    _assert_same_tree(trainer.state(), again.state())


# --------------------------------------------------------------------------- component states
def _filled(scheme: str, n: int = 40, **kw):
    rng = np.random.default_rng(0)
    buf = make_replay(scheme, 32, 3, 2, **kw)
    for _ in range(n):
        buf.add(
            rng.normal(size=3), rng.normal(size=2), float(rng.normal()), rng.normal(size=3), False
        )
    if isinstance(buf, ClassifiedReplay) and buf.segmentation_due:
        buf.segment(lambda o, a, r, o2, d: r * 2.0)
    for _ in range(3):
        b = buf.sample(8, rng, 0.5)
        buf.update_priorities(b.indices, rng.normal(size=8))
    return buf


@pytest.mark.parametrize("scheme", ["uniform", "per", "per+cla", "per+smallest"])
def test_replay_state_dict_round_trip_is_json_and_arrays(tmp_path, scheme):
    buf = _filled(scheme)
    state = buf.state_dict()
    save_checkpoint(tmp_path / "r.npz", state)  # only JSON values and arrays
    loaded = load_checkpoint(tmp_path / "r.npz")
    fresh = make_replay(scheme, 32, 3, 2)
    fresh.load_state_dict(loaded)
    _assert_same_tree(buf.state_dict(), fresh.state_dict())
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    for _ in range(3):  # both continue bit for bit, swaps and writes included
        a, b = buf.sample(8, rng_a, 0.7), fresh.sample(8, rng_b, 0.7)
        np.testing.assert_array_equal(a.indices, b.indices)
        np.testing.assert_array_equal(a.weights, b.weights)
        td = rng_a.normal(size=8)
        rng_b.normal(size=8)
        buf.update_priorities(a.indices, td)
        fresh.update_priorities(b.indices, td)
        for r in (buf, fresh):
            r.add([1.0, 2.0, 3.0], [0.5, 0.5], 1.0, [1.0, 2.0, 3.0], True)
    _assert_same_tree(buf.state_dict(), fresh.state_dict())


@pytest.mark.parametrize("scheme", ["per", "per+cla"])
def test_replay_load_of_a_bad_state_changes_nothing(scheme):
    buf = _filled(scheme)
    before = buf.state_dict()
    bad = buf.state_dict()
    per = bad["per"] if scheme == "per+cla" else bad
    per["steps"] = per["steps"] + 1  # breaks the write-pointer invariant
    with pytest.raises(ValueError, match="write_pointer|size"):
        buf.load_state_dict(bad)
    _assert_same_tree(before, buf.state_dict())
    other = make_replay(scheme, 32, 3, 2, alpha=0.3)
    with pytest.raises(ValueError, match="alpha"):
        other.load_state_dict(before)
    with pytest.raises(ValueError, match="format"):
        (
            PrioritizedReplay(32, 3, 2) if scheme == "per+cla" else ClassifiedReplay(32, 3, 2)
        ).load_state_dict(before)


def test_lifetime_noise_and_beta_state_dicts():
    life = LifetimeTracker(4)
    for t in range(9):
        life.on_write(t % 4, t)
    copy = LifetimeTracker(4)
    copy.load_state_dict(life.state_dict(), steps=9)
    np.testing.assert_array_equal(copy.lifetimes(), life.lifetimes())
    with pytest.raises(ValueError, match="birth"):
        LifetimeTracker(4).load_state_dict(life.state_dict(), steps=3)
    bad = life.state_dict()
    bad["n_records"] = 10**6
    with pytest.raises(ValueError, match="n_records"):
        LifetimeTracker(4).load_state_dict(bad)

    ou = OrnsteinUhlenbeck(2, ou_dt=1.0)
    ou.sample(np.random.default_rng(0))
    state = ou.state_dict()
    assert set(state) == {"x", "mu", "theta", "sigma", "dt", "dtype"}
    other = OrnsteinUhlenbeck(2, ou_dt=1.0)
    other.load_state_dict(state)
    np.testing.assert_array_equal(other.state, ou.state)
    with pytest.raises(ValueError, match="dt"):
        OrnsteinUhlenbeck(2, ou_dt=0.5).load_state_dict(state)

    beta = BetaSchedule()
    for _ in range(5):
        beta.step()
    s = beta.state_dict()
    assert s == {
        "format": "refcla.beta/1",
        "start": 0.4,
        "increment": 6.666e-6,
        "end": 1.0,
        "n_batches": 5,
    }
    b2 = BetaSchedule()
    b2.load_state_dict(s)
    assert b2.step() == beta.step()
    with pytest.raises(ValueError, match="start"):
        BetaSchedule(beta0=0.5).load_state_dict(s)
    with pytest.raises(ValueError, match="n_batches"):
        BetaSchedule().load_state_dict({**s, "n_batches": True})


def test_cla_state_records_a_non_default_frozen_rounding():
    """A floor-rounded buffer's state loads only into a floor-rounded buffer (CV4)."""
    floor = _filled("per+cla", frozen_rounding="floor")
    state = floor.state_dict()
    assert state["config"]["frozen_rounding"] == "floor"
    with pytest.raises(ValueError, match="frozen_rounding"):
        make_replay("per+cla", 32, 3, 2).load_state_dict(state)
    with pytest.raises(ValueError, match="frozen_rounding"):
        make_replay("per+cla", 32, 3, 2, frozen_rounding="floor").load_state_dict(
            _filled("per+cla").state_dict()
        )
    again = make_replay("per+cla", 32, 3, 2, frozen_rounding="floor")
    again.load_state_dict(state)
    _assert_same_tree(state, again.state_dict())
    # The default says nothing, so states written before the option existed still load.
    assert "frozen_rounding" not in _filled("per+cla").state_dict()["config"]
