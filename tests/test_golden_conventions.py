"""Named conventions and the stream unit of the cross-check kit (decisions CV1-CV7).

Each convention's alternative is a mutant of the example adapter; the kit must report
it as differing only by that convention and pass it with ``--convention``. The three
replay-object bugs the other units cannot see must each fail the stream unit, and only it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from refcla.golden import conventions as conv
from refcla.golden.format import check_file, data_dir
from refcla.golden.runner import load_cases
from refcla.golden.verify import check_adapter

B = "refcla.golden.adapters.broken:"

#: mutant -> (the convention it follows, the units whose cases it changes)
ALTERNATIVES = {
    "CurrentMaxPriorityAdapter": ({"max_priority": "current"}, {"replacement", "stream"}),
    "OnePlusEpsAdapter": ({"p1": "1+eps"}, {"replacement", "stream"}),
    "FloorFrozenAdapter": ({"frozen_rounding": "floor"}, {"classification_swap", "stream"}),
    "NoBoundaryTermAdapter": ({"eq10": "without_boundaries"}, {"memory"}),
    "OtherAdamaxAdapter": ({"adamax_eps": "inside_max"}, {"optimizers"}),
    "NoEpsAdamaxAdapter": ({"adamax_eps": "none"}, {"optimizers", "ddpg"}),
    "ZeroTerminalRewardAdapter": ({"terminal_reward": "0"}, {"envs"}),
}


def _cases(unit: str) -> list:
    return list(load_cases([data_dir() / f"{unit}.json"]))


def test_tags_are_exactly_the_conventions_that_change_an_output():
    for unit in ("replacement", "memory", "optimizers", "classification_swap"):
        for c in _cases(unit):
            found = conv.case_conventions(c.method, c.inputs, c.expected, c.atol, c.rtol)
            assert tuple(found) == c.conventions, (unit, c.tc_id)
    tags = {(c.unit, c.tc_id): c.conventions for c in load_cases()}
    assert "max_priority" in tags[("replacement", 2)]
    assert tags[("classification_swap", 10)] == ("frozen_rounding",)  # N = 13, F = 2.6
    assert tags[("classification_swap", 1)] == ()  # N f = 4: both roundings agree
    assert tags[("memory", 1)] == ()  # plain PER has no N_Extra
    assert all(tags[("stream", k)] for k in (1, 2, 3, 4))


def test_a_version_1_file_is_still_read():
    doc = json.loads((data_dir() / "beta.json").read_text(encoding="utf-8"))
    doc["schema"] = "golden-v1.json"
    for g in doc["testGroups"]:
        for t in g["tests"]:
            t.pop("conventions")
    check_file(doc, "beta.json")
    doc["schema"] = "golden-v2.json"
    with pytest.raises(ValueError, match="conventions"):
        check_file(doc, "beta.json")


def test_the_on_the_fly_expected_of_refcla_s_own_values_is_the_shipped_one():
    from refcla.golden.compare import compare

    for unit in ("replacement", "memory", "stream"):
        for c in _cases(unit):
            fresh = conv.expected_under(c.method, c.inputs, {}, c.expected)
            assert compare(c.expected, fresh, 0.0, 0.0) is None, (unit, c.tc_id)


@pytest.mark.parametrize("name", sorted(ALTERNATIVES))
def test_each_alternative_mutant_is_a_convention_difference_and_passes_with_the_option(name):
    setting, units = ALTERNATIVES[name]
    report = check_adapter(adapter=B + name)
    assert report.ok, report.format_table()
    status = report.unit_status()
    assert {u for u, s in status.items() if s == "convention"} == units
    assert not report.failures()
    ((key, value),) = setting.items()
    differing = [r for r in report.results if r.status == "convention"]
    assert all(r.passes_under == setting for r in differing)
    decision = conv.CONVENTIONS[key].decision
    text = f"differs from refcla's convention {key} ({decision}); passes under {key}={value}"
    assert all(r.detail == text for r in differing)
    table = report.format_table()
    assert f"check with --convention {key}={value}" in table
    again = check_adapter(adapter=B + name, units=sorted(units), conventions=setting)
    assert again.ok and again.counts()["convention"] == 0, again.format_table()
    assert again.counts()["pass"] == len(again.results)
    # refcla itself, checked under the alternative, is the mirror image.
    mirror = check_adapter(
        adapter="refcla.golden.adapters.refcla_adapter:RefclaAdapter",
        units=sorted(units),
        conventions=setting,
    )
    assert mirror.ok and mirror.counts()["convention"] == len(differing)
    assert all("the convention asked for" in r.detail for r in mirror.results if r.detail)


def test_a_real_bug_in_a_tagged_case_stays_a_failure():
    report = check_adapter(adapter=B + "BrokenAdapter", units=["classification_swap"])
    by_id = {r.case.tc_id: r for r in report.results}
    assert by_id[10].case.conventions == ("frozen_rounding",)
    assert by_id[10].status == "fail" and report.counts()["convention"] == 0


def test_cli_convention_option(capsys):
    import argparse

    from refcla.golden.cli import add_golden_parser

    parser = argparse.ArgumentParser(prog="refcla")
    add_golden_parser(parser.add_subparsers(dest="command"))
    base = ["golden", "check", "--adapter", B + "FloorFrozenAdapter", "--units", "memory"]
    for bad in ("frozen_rounding", "nope=1", "frozen_rounding=ceil"):
        args = parser.parse_args([*base, "--convention", bad])
        assert args.func(args) == 2
        assert "FAILED: ValueError" in capsys.readouterr().err
    args = parser.parse_args(
        [
            "golden",
            "check",
            "--adapter",
            B + "FloorFrozenAdapter",
            "--units",
            "classification_swap",
            "--json",
        ]
    )
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["units"] == {"classification_swap": "convention"}
    assert {c["tcId"] for c in out["cases"] if c["passes_under"]} == {10, 12}
    args = parser.parse_args(
        [
            "golden",
            "check",
            "--adapter",
            B + "FloorFrozenAdapter",
            "--units",
            "classification_swap",
            "--convention",
            "frozen_rounding=floor",
            "-q",
        ]
    )
    assert args.func(args) == 0
    assert "12 passed, 0 failed" in capsys.readouterr().out


def test_frozen_rounding_option():
    from refcla.replay.cla import ClassifiedReplay
    from refcla.replay.config import ReplayConfig, n_frozen

    assert n_frozen(669, 0.2) == 134 and n_frozen(669, 0.2, "floor") == 133
    assert n_frozen(20, 0.2, "floor") == 4  # 20 * 0.2 is 4 + 2^-50
    with pytest.raises(ValueError, match="frozen_rounding"):
        ReplayConfig(frozen_rounding="ceil")
    with pytest.raises(ValueError, match="frozen_rounding"):
        n_frozen(10, 0.2, "nearest")
    buf = ClassifiedReplay(669, 1, 1, frozen_rounding="floor", track_lifetimes=False)
    assert buf.n_frozen == 133 and ClassifiedReplay(669, 1, 1).n_frozen == 134


def test_eq10_without_boundaries():
    from refcla.replay.memory import equal_memory_capacity, extra_words, memory_report

    idp = "inverted_double_pendulum"
    assert memory_report(idp, "per+cla", 669)["paper"]["total_bytes"] == 133948
    paper = memory_report(idp, "per+cla", 669, boundaries=False)["paper"]
    assert paper["total_bytes"] == 133820 and paper["extra_words"]["boundaries"] == 0
    assert extra_words(669, 16, False)["total"] == extra_words(669, 16)["total"] - 16
    assert equal_memory_capacity(idp, 669, 16, False) == 697
    with pytest.raises(TypeError, match="boundaries"):
        extra_words(669, 16, 1)


def test_adamax_eps_placements():
    from refcla.agent.optim import Adamax

    with pytest.raises(ValueError, match="eps_placement"):
        Adamax(3, 1e-3, eps_placement="torch")
    g = np.array([[0.5, 0.0, -2.0], [0.1, 0.0, 0.3]])
    out = {}
    for placement in ("denominator", "inside_max", "none"):
        opt = Adamax(3, 1e-3, eps=1e-3, eps_placement=placement)
        theta = np.array([1.0, 2.0, 3.0])
        for row in g:
            opt.step(theta, row.copy())
        out[placement] = (theta, opt.u.copy())
    # Written out: m and u after two steps, then each placement's update.
    m1 = 0.1 * g[0]
    m2 = 0.9 * m1 + 0.1 * g[1]
    for placement, (theta, u) in out.items():
        extra = 1e-3 if placement == "inside_max" else 0.0
        u1 = np.abs(g[0]) + extra
        u2 = np.maximum(0.999 * u1, np.abs(g[1]) + extra)
        assert np.allclose(u, u2, rtol=1e-15, atol=0), placement
        den1 = u1 + (1e-3 if placement == "denominator" else 0.0)
        den2 = u2 + (1e-3 if placement == "denominator" else 0.0)
        step1 = np.divide(m1, den1, out=np.zeros(3), where=den1 > 0) * 1e-3 / 0.1
        step2 = np.divide(m2, den2, out=np.zeros(3), where=den2 > 0) * 1e-3 / (1 - 0.81)
        assert np.allclose(theta, [1.0, 2.0, 3.0] - step1 - step2, rtol=1e-14), placement
        assert theta[1] == 2.0  # the zero-gradient coordinate stays put, no 0/0
    assert not np.array_equal(out["denominator"][0], out["none"][0])


_STREAM_BUGS = ("BetaPerTransitionAdapter", "SquaredTdAdapter", "PointerResetAdapter")


@pytest.mark.parametrize("name", _STREAM_BUGS)
def test_stream_mutants_are_flagged(name):
    report = check_adapter(adapter=B + name)
    status = report.unit_status()
    assert status["stream"] == "FAIL", report.format_table()
    assert {u for u, s in status.items() if s == "FAIL"} == {"stream"}
    first = report.output_status()["stream"]
    wanted = {
        "BetaPerTransitionAdapter": "beta",
        "SquaredTdAdapter": "priorities",
        "PointerResetAdapter": "s_ptr",
    }[name]
    assert first[wanted]["status"] == "FAIL"
    if name == "PointerResetAdapter":  # PER cases have no pointers and still pass
        passed = {
            r.case.tc_id for r in report.results if r.case.unit == "stream" and r.status == "pass"
        }
        assert passed == {1, 2}


@pytest.mark.parametrize(
    ("name", "causes"),
    [("PointerResetAdapter", ("s_ptr", "swaps")), ("BetaPerTransitionAdapter", ("beta",))],
)
def test_a_stream_failure_names_its_cause_first(name, causes):
    """The first difference of a stream case is the earliest step, causes before effects:
    a reset pointer shows as a wrong swap partner or pointer, not as the priorities or
    segment lengths it later moves; a β advanced per transition shows as β."""
    report = check_adapter(adapter=B + name, units=["stream"])
    failed = [r for r in report.results if r.status == "fail"]
    assert failed
    for r in failed:
        assert r.mismatch is not None, r.detail
        assert r.mismatch.path.split("[")[0] in causes, r.detail
