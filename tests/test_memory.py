"""Eq. (10) and Table I accounting: the paper's figures, and refcla's real bytes apart."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.cli import main
from refcla.replay import memory
from refcla.replay.schemes import make_replay

IDP = "inverted_double_pendulum"
IP = "inverted_pendulum"


def test_record_words_are_the_papers():
    assert memory.record_words(*memory.TASK_SHAPES[IP]) == 10
    assert memory.record_words(*memory.TASK_SHAPES[IDP]) == 24


def test_idp_per_m10000_is_1920_kb():
    r = memory.memory_report(task=IDP, scheme="per", capacity=10000, n_segments=16)
    p = r["paper"]
    assert p["records_words"] == 240_000
    assert p["extra_words"]["total"] == 0
    assert p["total_bytes"] == 1_920_000
    assert p["total_kb"] == 1920
    assert p["per_equal_memory_capacity"] == 10000


def test_idp_per_cla_n669_is_134_kb():
    r = memory.memory_report(task=IDP, scheme="per+cla", capacity=669, n_segments=16)
    p = r["paper"]
    e = p["extra_words"]
    assert p["records_words"] * 8 == 128_448
    assert e["pointers"] == 16 * 10 / 64 == 2.5  # ceil(log2 669) = 10 bits
    assert e["lists"] == 669 and e["boundaries"] == 16
    assert e["total"] * 8 == 5_500
    assert p["total_bytes"] == 133_948
    assert round(p["total_kb"]) == 134
    # M of equal memory: 16,743.5 words / 24 = 697.6 records, to the nearest: 698.
    assert p["per_equal_memory_capacity"] == 698
    assert memory.equal_memory_capacity(IDP, 669, n_segments=16) == 698


@given(N=st.integers(1, 2**40), S=st.integers(1, 64))
def test_pointer_bits_are_ceil_log2(N, S):
    e = memory.extra_words(N, S)
    exact = 0 if N == 1 else math.ceil(math.log2(N))  # float log2 is exact enough here
    assert e["pointers"] * 64 == S * exact
    assert e["lists"] == N and e["boundaries"] == S


def test_table_i_rows():
    r = memory.memory_report(task=IP, scheme="per+cla", capacity=1000, n_segments=16, phi=0.25)
    t = r["paper"]["table_I"]
    assert t["inferences"] == 1000 + 250  # (1 + phi) N per N steps
    assert t["sorted_elements"] == 250 and t["listed_elements"] == 1000
    per = memory.memory_report(task=IP, scheme="per", capacity=1000)["paper"]["table_I"]
    assert per["inferences"] == 1000 and per["sorted_elements"] == 1000


@pytest.mark.parametrize("scheme", ["uniform", "per", "per+cla", "per+smallest"])
def test_allocated_bytes_are_the_real_buffers(scheme):
    r = memory.memory_report(task=IDP, scheme=scheme, capacity=100, n_segments=8)
    options = {"n_segments": 8} if scheme == "per+cla" else {}
    buf = make_replay(scheme, 100, 11, 1, **options)
    assert r["allocated"]["nbytes"] == buf.nbytes
    assert r["allocated"]["lifetime_nbytes"] == buf.lifetime.nbytes
    # Real bytes exceed the paper's count (done flags, priorities, trees, work arrays).
    assert r["allocated"]["nbytes"] > r["paper"]["total_bytes"]
    r32 = memory.memory_report(task=IDP, scheme=scheme, capacity=100, dtype=np.float32)
    assert r32["allocated"]["nbytes"] < r["allocated"]["nbytes"]
    assert r32["paper"] == memory.memory_report(task=IDP, scheme=scheme, capacity=100)["paper"]


def test_format_report_text_and_json():
    r = memory.memory_report(task=IDP, scheme="per+cla", capacity=669, n_segments=16)
    text = memory.format_report(r)
    for needle in ("128,448", "5,500", "133,948", "698", "N_Extra: pointers", "nbytes"):
        assert needle in text
    assert json.loads(memory.format_report(r, as_json=True)) == json.loads(json.dumps(r))


def test_cli_memory(capsys):
    assert main(["memory", "--task", IDP, "--scheme", "per", "--capacity", "10000"]) == 0
    assert "1,920,000" in capsys.readouterr().out
    code = main(["memory", "--scheme", "per+cla", "--capacity", "669", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["paper"]["total_bytes"] == 133_948
    assert main(["memory", "--capacity", "0"]) == 2
    assert "capacity" in capsys.readouterr().err


@pytest.mark.parametrize(
    "kwargs, exc",
    [
        (dict(task="cartpole"), ValueError),
        (dict(scheme="dqn"), ValueError),
        (dict(capacity=0), ValueError),
        (dict(capacity=True), TypeError),
        (dict(capacity=10.0), TypeError),
        (dict(n_segments=0), ValueError),
        (dict(phi=0.0), ValueError),
        (dict(phi="1"), TypeError),
    ],
)
def test_rejects_bad_arguments(kwargs, exc):
    args = dict(task=IDP, scheme="per+cla", capacity=669, n_segments=16) | kwargs
    with pytest.raises(exc):
        memory.memory_report(**args)


# The allocated bytes the allocating implementation (before memory.py became arithmetic)
# reported: (scheme, N, S, phi, dtype, nbytes, lifetime_nbytes); tasks IDP, but IP at 1000.
OLD_ALLOCATED = [
    ("uniform", 1, 1, 1.0, "float64", 217, 2072),
    ("uniform", 669, 16, 1.0, "float64", 150853, 12760),
    ("uniform", 1000, 8, 0.25, "float32", 65384, 18056),
    ("per", 3, 16, 1.0, "float64", 667, 2104),
    ("per", 10000, 16, 0.5, "float64", 2272144, 162056),
    ("per", 65537, 32, 1.0, "float32", 8978537, 1050648),
    ("per+cla", 1, 1, 1.0, "float64", 4409, 2072),
    ("per+cla", 3, 16, 1.0, "float64", 5403, 2104),
    ("per+cla", 669, 16, 1.0, "float64", 176901, 12760),
    ("per+cla", 1000, 8, 0.25, "float32", 95768, 18056),
    ("per+cla", 10000, 16, 0.5, "float64", 2556784, 162056),
    ("per+cla", 65537, 32, 1.0, "float32", 11080873, 1050648),
    ("per+smallest", 1, 1, 1.0, "float64", 233, 2072),
    ("per+smallest", 669, 16, 1.0, "float64", 167237, 12760),
    ("per+smallest", 1000, 8, 0.25, "float32", 81768, 18056),
    ("per+smallest", 65537, 32, 1.0, "float32", 11075689, 1050648),
]


@pytest.mark.parametrize("scheme, N, S, phi, dtype, nbytes, lifetime_nbytes", OLD_ALLOCATED)
def test_allocated_bytes_equal_the_allocating_implementations(
    scheme, N, S, phi, dtype, nbytes, lifetime_nbytes
):
    task = IP if N == 1000 else IDP
    r = memory.memory_report(task, scheme, N, n_segments=S, phi=phi, dtype=getattr(np, dtype))
    assert r["allocated"] == {
        "dtype": dtype,
        "nbytes": nbytes,
        "lifetime_nbytes": lifetime_nbytes,
    }


@pytest.mark.parametrize("scheme", ["uniform", "per", "per+cla", "per+smallest"])
@pytest.mark.parametrize("N", [1, 2, 5, 64, 65, 1023, 1024, 1025, 4097])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_computed_bytes_follow_the_buffers_refcla_builds(scheme, N, dtype):
    """The arithmetic mirrors the constructors; a change of layout there fails here."""
    for task, (obs_dim, act_dim) in memory.TASK_SHAPES.items():
        for S, phi in ((1, 1.0), (16, 0.3)):
            options = {"dtype": dtype, "track_lifetimes": True}
            if scheme == "per+cla":
                options.update(n_segments=S, phi=phi)
            buf = make_replay(scheme, N, obs_dim, act_dim, **options)
            r = memory.memory_report(task, scheme, N, n_segments=S, phi=phi, dtype=dtype)
            assert r["allocated"]["nbytes"] == buf.nbytes, (task, S, phi)
            assert r["allocated"]["lifetime_nbytes"] == buf.lifetime.nbytes
    # Global IS normalisation keeps a min tree too (the run's memory check counts it).
    obs_dim, act_dim = memory.TASK_SHAPES["inverted_double_pendulum"]
    buf = make_replay(scheme, N, obs_dim, act_dim, dtype=dtype, weight_norm="global")
    got = memory.allocated_bytes(scheme, N, obs_dim, act_dim, dtype=dtype, weight_norm="global")
    assert got["nbytes"] == buf.nbytes


def test_dtype_spellings_and_bad_dtypes():
    base = memory.memory_report(IDP, "per", 100, dtype=np.float32)
    for spelling in ("float32", np.dtype("float32"), "f4"):
        assert memory.memory_report(IDP, "per", 100, dtype=spelling) == base
    assert memory.memory_report(IDP, "per", 100, dtype=float) == memory.memory_report(
        IDP, "per", 100
    )
    with pytest.raises(ValueError, match="dtype"):
        memory.memory_report(IDP, "per", 100, dtype=np.int64)
    with pytest.raises(ValueError, match=r"dtype must be one of \['float64', 'float32'\]"):
        memory.memory_report(IDP, "per", 100, dtype="no-such-type")
    with pytest.raises(TypeError, match="dtype"):
        memory.memory_report(IDP, "per", 100, dtype=object())


def test_scheme_names_are_refclas():
    from refcla.replay.schemes import SCHEMES

    assert memory.SCHEME_NAMES == SCHEMES


def test_memory_report_computes_without_numpy_at_any_capacity():
    """Pure arithmetic: no NumPy, Numba or MuJoCo, and N = 10**12 allocates nothing."""
    code = (
        "import sys, json\n"
        "from refcla import memory\n"
        "r = memory.memory_report('inverted_double_pendulum', 'per+cla', 10**12, phi=0.5)\n"
        "heavy = [m for m in ('numpy', 'numba', 'mujoco') if m in sys.modules]\n"
        "print(json.dumps({'heavy': heavy, 'report': r}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    data = json.loads(out.stdout)
    assert data["heavy"] == []
    r = data["report"]
    N, T, n = 10**12, 2**40, 5 * 10**11
    per = N * 24 * 8 + N + 8 * N + 16 * T
    cla = 4 * 16 * 8 + 3 * N * 8 + n * 8 + 8 * 64 * 8 + 4 * 8
    assert r["allocated"]["nbytes"] == per + cla
    assert r["allocated"]["lifetime_nbytes"] == 16 * N + 4 * 64 * 8 + 8
    assert r["paper"]["records_words"] == 24 * N
    assert r["paper"]["extra_words"]["pointers"] == 16 * 40 / 64


def test_cli_memory_at_a_huge_capacity(capsys):
    assert main(["memory", "--capacity", str(10**12)]) == 0
    assert "1,000,000,000,000" in capsys.readouterr().out
