"""Peer adapters (validation/peers) through the cross-check kit.

The cpprb and Tianshou runs need those packages (the ``peers`` extra) and are skipped
with a reason otherwise; the declaration and page tests need no peer.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from refcla.cli import main as refcla_main  # noqa: E402
from refcla.golden.capabilities import FEATURES, parse_capabilities  # noqa: E402
from validation.peers import _declare, report  # noqa: E402


def _needs(package: str) -> pytest.MarkDecorator:
    missing = importlib.util.find_spec(package) is None
    return pytest.mark.skipif(missing, reason=f"{package} is not installed (the peers extra)")


def _check(adapter: str, units: str, capsys: pytest.CaptureFixture) -> dict:
    capsys.readouterr()
    code = refcla_main(["golden", "check", "--adapter", adapter, "--units", units, "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code in (0, 1)
    return doc


def _case(doc: dict, unit: str, tc_id: int) -> dict:
    return next(c for c in doc["cases"] if c["unit"] == unit and c["tcId"] == tc_id)


@pytest.mark.parametrize(
    "spec",
    [f"{p.adapter}" for p in report.PEERS],
)
def test_every_adapter_declaration_is_accepted_by_the_kit(spec: str) -> None:
    module_name, obj = spec.split(":")
    module = __import__(module_name, fromlist=[obj])
    adapter_cls = getattr(module, obj)
    caps = parse_capabilities(adapter_cls.capabilities.fget(adapter_cls))
    assert caps.to_json(), f"{spec} declares nothing"
    # what the kit cannot take yet is kept aside, never passed on; nothing is left (PK3)
    waiting = adapter_cls.waiting
    assert set(_declare.pending(waiting)) == set(waiting) - set(FEATURES)
    assert _declare.pending(waiting) == {}


def test_merge_passes_on_only_keys_the_kit_knows() -> None:
    merged = _declare.merge({"min_tree": False}, {"sampler": "iid", "no_such_key": 1})
    assert merged == {"min_tree": False, "sampler": "iid"}
    assert _declare.pending({"sampler": "iid", "no_such_key": 1}) == {"no_such_key": 1}


@_needs("cpprb")
def test_cpprb_global_normalisation_and_own_randomness_are_na(capsys) -> None:
    doc = _check("validation.peers.cpprb_adapter:CpprbAdapter", "sampling,replacement", capsys)
    batch = _case(doc, "sampling", 1)  # BatchNorm: cpprb normalises globally only
    assert batch["status"] == "n/a"
    assert "weight_norm='batch'" in batch["detail"] and "only 'global'" in batch["detail"]
    glob = _case(doc, "sampling", 2)
    assert glob["outputs"]["indices"]["status"] == "n/a"
    assert "no injectable randomness" in glob["outputs"]["indices"]["detail"]
    smallest = _case(doc, "replacement", 5)
    assert smallest["status"] == "n/a" and "only 'fifo'" in smallest["detail"]
    # p1 = 1 + eps: the first add's priority is not the paper's 1; a kit with named
    # conventions reports the case as one, an older kit as a failing max_priority
    first = _case(doc, "replacement", 4)
    assert "FirstPriorityOne" in first["flags"]
    assert first["outputs"]["addresses"]["status"] == "pass"
    if first["status"] == "convention":
        assert first["passes_under"] == {"p1": "1+eps"}
    else:
        assert first["outputs"]["max_priority"]["status"] == "fail"


@_needs("tianshou")
def test_tianshou_at_its_eps_and_lo_hi_intervals_are_design_differences(capsys) -> None:
    doc = _check(
        "validation.peers.tianshou_adapter:TianshouAdapter", "sumtree,sampling,replacement", capsys
    )
    # its fixed eps: the cases run at it, recomputed by refcla (PK7)
    assert any("declared epsilon" in n for n in doc["notes"])
    assert _case(doc, "replacement", 1)["status"] == "pass"
    assert _case(doc, "sampling", 1)["outputs"]["priorities"]["status"] == "pass"
    first = _case(doc, "sumtree", 1)
    assert first["outputs"]["argmin"]["status"] == "n/a"
    assert first["outputs"]["argmin"]["category"] == "design difference"
    assert first["outputs"]["leaves"]["status"] == "pass"
    # (lo, hi] intervals, declared: the boundary queries match the declared answer (PK2)
    assert "Boundary" in first["flags"]
    v = first["outputs"]["indices"]
    assert v["status"] == "n/a" and v["category"] == "design difference"
    assert "(lo, hi] intervals" in v["detail"]
    # a query at the total, which Tianshou refuses: unexplained, with the case's hint
    at_total = _case(doc, "sumtree", 2)["outputs"]["indices"]
    assert at_total["category"] == "unexplained" and "QueryAtTotal:" in at_total["hint"]


def test_the_page_is_rebuilt_from_stored_results() -> None:
    stored = sorted((ROOT / "validation" / "peers" / "results").glob("*.json"))
    if not stored:
        pytest.skip("no stored peer results")
    results = [json.loads(p.read_text()) for p in stored]
    page = report.render(results)
    for r in results:
        assert f"| {r['peer']} |" in page
    for bug in report.KNOWN_BUGS:
        assert bug["bug"] in page
    assert (ROOT / "docs" / "peers.md").read_text() == report.render(
        [
            json.loads((ROOT / "validation/peers/results" / f"{p.name}.json").read_text())
            for p in report.PEERS
            if (ROOT / "validation/peers/results" / f"{p.name}.json").exists()
        ]
    )


def test_known_bugs_point_at_places_the_kit_reports() -> None:
    """Each real bug of issue 14 sits where the stored results show the kit's own
    ``unexplained`` verdict (or, for TorchRL, the loader error that kept it from running)."""
    folder = ROOT / "validation" / "peers" / "results"
    results = {p.stem: json.loads(p.read_text()) for p in folder.glob("*.json")}
    if not results:
        pytest.skip("no stored peer results")
    for bug in report.KNOWN_BUGS:
        r = results.get(bug["peer"])
        if r is None:
            continue
        text = report._verdict_at(r, bug["where"])
        if r.get("status") == "run" and "masked_by" in bug:
            # The masking bug stops the kit first, and the page says so.
            assert text.startswith("error **unexplained**"), (bug["bug"], text)
            assert "was not reached" in text, (bug["bug"], text)
        elif r.get("status") == "run":
            # An exception out of the peer is an error, a wrong value a failure: both are
            # the kit's "unexplained".
            assert text.startswith(("fail **unexplained**", "error **unexplained**")), (
                bug["bug"],
                text,
            )
        else:
            assert text.startswith("not run here: ImportError"), (bug["bug"], text)
