"""Run the cross-check kit on every peer library and rebuild ``docs/peers.md``.

``python -m validation.peers.report`` runs, for each peer whose package imports in the
interpreter given for it (``--python PEER=PATH``, default this one), the kit's three
checks through refcla's own command line:

1. ``refcla golden check --adapter ... --json`` on the replay units;
2. ``refcla conformance --adapter ... --profile dev`` (results read from pytest's JUnit XML);
3. ``refcla golden stat --adapter ... --json``, the statistical mode (:func:`_statistical`).

Each peer's raw result goes to ``validation/peers/results/PEER.json``; the page is then
built from those files only, so ``--from-results`` rebuilds it without any peer
installed. Every verdict, reason and classification on the page is the kit's own
output: the ``category`` of each failing or n/a output (``design difference``,
``convention``, ``unexplained``, decision PK1), its n/a reason and hint, the
``convention:`` outcome of a conformance property (PK8) and the statistical checks.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["PEERS", "KNOWN_BUGS", "run_one", "render", "main"]

ROOT = Path(__file__).resolve().parents[2]
RESULTS = Path(__file__).resolve().parent / "results"
PAGE = ROOT / "docs" / "peers.md"
UNITS = "sumtree,sampling,replacement,beta"
PROFILE = "dev"
#: Why a peer's conformance run may be left out (``--no-conformance``).
NO_CONFORMANCE = (
    " (left out for flashbax: JAX compiles its buffer again for every Hypothesis example, "
    "which makes the run very slow)"
)
#: Mini-batches per statistical scenario (the kit's default, 128,000 draws at K = 64).
STAT_BATCHES = 2000


@dataclass(frozen=True)
class Peer:
    """One adapter to run: its report name, ``MODULE:OBJECT`` and the package it needs."""

    name: str
    adapter: str
    package: str


PEERS = (
    Peer("cpprb", "validation.peers.cpprb_adapter:CpprbAdapter", "cpprb"),
    Peer("tianshou", "validation.peers.tianshou_adapter:TianshouAdapter", "tianshou"),
    Peer("flashbax", "validation.peers.flashbax_adapter:FlashbaxAdapter", "flashbax"),
    Peer("torchrl", "validation.peers.torchrl_adapter:TorchrlAdapter", "torchrl"),
    Peer("torchrl-float64", "validation.peers.torchrl_adapter:TorchrlFloat64Adapter", "torchrl"),
)

#: The real bugs issue 14 lists, each with the place where the kit should flag it: a
#: golden case (unit, tcId, output) or a conformance property. The page prints the kit's
#: verdict at that place; it adds no judgement of its own.
KNOWN_BUGS: tuple[dict[str, Any], ...] = (
    {
        "peer": "torchrl-float64",
        "bug": "a float64 buffer cannot take a single add (the default priority 1.0 "
        "reaches the float64 tree as a float32 tensor)",
        "reproduce": "PrioritizedReplayBuffer(alpha=0.6, beta=0.4, dtype=torch.float64, "
        "storage=LazyTensorStorage(4)).add(torch.tensor([0.0]))  # RuntimeError: expected "
        "scalar type Double but found Float",
        "where": {"unit": "replacement", "tcId": 4, "output": "addresses"},
    },
    {
        "peer": "torchrl-float64",
        "bug": "with float64 trees and batch size 1 the IS weight is a float32 0-dim tensor",
        "reproduce": "rb.sample(1, return_info=True)[1]['priority_weight'].dtype  # float32",
        "where": {"scenario": "single", "check": "weights"},
        # In 0.15.0 no public call fills a float64 buffer (the bug above), so the kit's
        # check of the lone weight is not reached on the real library; the same check
        # catches a float32 weight on a mutant (tests/test_golden_statistical.py).
        "masked_by": "a float64 buffer cannot take a single add",
    },
    {
        "peer": "flashbax",
        "bug": "new items get an integer-truncated max priority (jnp.full_like of the int "
        "item indices): after a priority 5, a new leaf is 2.0, not 5^0.6 = 2.63",
        "reproduce": "buf = make_prioritised_item_buffer(4, 1, 1, priority_exponent=0.6); "
        "add; set_priorities([0], [5.0]); add; sum_tree.get_batch(tree, [1])  # 2.0",
        "where": {"unit": "replacement", "tcId": 1, "output": "priorities"},
    },
    {
        "peer": "flashbax",
        "bug": "float32 delta updates corrupt leaves as well as the root (two leaves lowered "
        "from 1 to 1e-6 read 1.0133e-6)",
        "reproduce": "set_batch_scan(init(2), [0, 1], [1, 1]) then [1e-6, 1e-6]; "
        "get_batch(state, [0, 1])  # 1.0133e-06, not 1e-06",
        "where": {"unit": "sumtree", "tcId": 20, "output": "leaves"},
    },
    {
        "peer": "flashbax",
        "bug": "a query that reaches the total (a float32 uniform rounded to 1.0) returns a "
        "padding index with P = 0",
        "reproduce": "sum_tree.sample(state, query_value=1.0) on capacity 3 (depth 2)  # 3",
        "where": {"unit": "sumtree", "tcId": 3, "output": "indices"},
    },
)


# --------------------------------------------------------------------------- running
def _cli(python: str) -> list[str]:
    return [python, "-c", "import sys; from refcla.cli import main; sys.exit(main())"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def _golden(python: str, peer: Peer) -> dict[str, Any]:
    """``refcla golden check --json`` (the kit takes the declared precision itself)."""
    cmd = [*_cli(python), "golden", "check", "--adapter", peer.adapter, "--units", UNITS, "--json"]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(), cwd=ROOT)
    out: dict[str, Any] = {
        "command": " ".join(["refcla", *cmd[3:]]),
        "exit_code": proc.returncode,
        "seconds": round(time.monotonic() - t0, 1),
    }
    try:
        out["report"] = json.loads(proc.stdout)
    except json.JSONDecodeError:
        out["error"] = (proc.stderr.strip() or proc.stdout.strip())[-2000:]
    return out


def _conformance(python: str, peer: Peer) -> dict[str, Any]:
    """``refcla conformance`` with pytest's JUnit XML for per-property outcomes."""
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "junit.xml"
        cmd = [*_cli(python), "conformance", "--adapter", peer.adapter, "--profile", PROFILE, "-q"]
        proc = subprocess.run(
            [*cmd, "--", f"--junitxml={xml}"], capture_output=True, text=True, env=_env(), cwd=ROOT
        )
        lines = proc.stdout.strip().splitlines()
        out: dict[str, Any] = {
            "command": " ".join(["refcla", *cmd[3:]]),
            "exit_code": proc.returncode,
            "summary": next((ln for ln in lines if ln.startswith("refcla conformance")), ""),
            "reproduce": [
                ln.strip() for ln in lines if ln.lstrip().startswith(("reproduce", "or "))
            ],
            "properties": {},
        }
        if not xml.exists():
            out["error"] = (proc.stderr.strip() or proc.stdout.strip())[-2000:]
            return out
        for case in ET.parse(xml).getroot().iter("testcase"):
            status, message = "pass", ""
            for tag, name in (("failure", "fail"), ("error", "error"), ("skipped", "skip")):
                node = case.find(tag)
                if node is not None:
                    status = name
                    message = (node.get("message") or "").strip()
                    if name == "skip" and "convention:" in message:
                        status = "convention"  # the kit's xfail for a convention (PK8)
                        message = message[message.index("convention:") :]
                    break
            out["properties"][case.get("name", "?")] = {
                "status": status,
                "message": " ".join(message.split())[:300],
            }
    return out


def _statistical(python: str, peer: Peer, batches: int) -> dict[str, Any]:
    """``refcla golden stat --adapter ... --json`` with ``batches`` mini-batches per scenario."""
    cmd = [*_cli(python), "golden", "stat", "--adapter", peer.adapter, "--json"]
    cmd += ["--batches", str(batches)]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(), cwd=ROOT)
    out: dict[str, Any] = {
        "command": " ".join(["refcla", *cmd[3:]]),
        "exit_code": proc.returncode,
        "seconds": round(time.monotonic() - t0, 1),
    }
    try:
        out["report"] = json.loads(proc.stdout)
        out["status"] = "run"
    except json.JSONDecodeError:
        out["status"] = "error"
        out["reason"] = (proc.stderr or proc.stdout).strip()[-2000:]
    return out


def run_one(name: str) -> dict[str, Any]:
    """Run the kit on one peer in this interpreter's environment; the raw result."""
    peer = next(p for p in PEERS if p.name == name)
    python = sys.executable
    result: dict[str, Any] = {"peer": peer.name, "adapter": peer.adapter, "package": peer.package}
    try:
        importlib.import_module(peer.package)
    except Exception as exc:  # not installed, or broken in this environment
        result["status"] = "not installed"
        result["reason"] = f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
        return result
    module_name, obj = peer.adapter.split(":")
    module = importlib.import_module(module_name)
    result["peer_version"] = module.peer_version()
    adapter = getattr(module, obj)()
    from refcla.golden.capabilities import parse_capabilities
    from validation.peers._declare import pending

    result["capabilities"] = parse_capabilities(adapter.capabilities).to_json()
    result["pending"] = pending(adapter.waiting)
    blocked = getattr(module, "unavailable", lambda: None)()
    if blocked:
        result["status"] = "not run here"
        result["reason"] = blocked
        return result
    from importlib.metadata import version

    result["refcla_version"] = version("refcla")
    result["status"] = "run"
    result["golden"] = _golden(python, peer)
    if os.environ.get("REFCLA_PEERS_NO_CONFORMANCE") == "1":
        result["conformance"] = {"summary": "not run (--no-conformance)", "properties": {}}
    else:
        result["conformance"] = _conformance(python, peer)
    batches = int(os.environ.get("REFCLA_PEERS_STAT_BATCHES", STAT_BATCHES))
    result["statistical"] = _statistical(python, peer, batches)
    return result


def _run_in(python: str, name: str, no_conformance: bool = False) -> dict[str, Any]:
    env = _env()
    if no_conformance:
        env["REFCLA_PEERS_NO_CONFORMANCE"] = "1"
    proc = subprocess.run(
        [python, "-m", "validation.peers.report", "--one", name],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    try:
        return json.loads(proc.stdout)
    except json.JSONDecodeError:
        tail = (proc.stderr.strip() or proc.stdout.strip()).splitlines()[-1:] or ["no output"]
        return {"peer": name, "status": "not installed", "reason": tail[0][:300]}


# ------------------------------------------------------------------------- rendering
def _case_notes() -> dict[str, dict[str, str]]:
    folder = ROOT / "refcla" / "golden" / "data"
    out: dict[str, dict[str, str]] = {}
    for unit in UNITS.split(","):
        path = folder / f"{unit}.json"
        if path.exists():
            out[unit] = json.loads(path.read_text()).get("notes", {})
    return out


def _cell(status: str) -> str:
    return {"pass": "pass", "FAIL": "**FAIL**", "fail": "**FAIL**", "n/a": "n.a."}.get(
        status, status
    )


def _classify(verdict: dict[str, Any]) -> str:
    """The kit's category of a failing output (``golden check --json``, decision PK1)."""
    return verdict.get("category") or "no category from the kit"


def render(results: list[dict[str, Any]]) -> str:
    """``docs/peers.md`` from the stored results."""
    notes = _case_notes()
    run = [r for r in results if r.get("status") == "run"]
    lines = [
        "# Peer libraries through the cross-check kit",
        "",
        "<!-- generated by `python -m validation.peers.report`; do not edit by hand -->",
        "",
        "Four PER libraries, each behind an adapter in `validation/peers/` that translates",
        "its API into the kit's protocol and declares what it does differently",
        "([capabilities](cross-check.md#capabilities)); nothing in a peer is corrected.",
        "Every verdict, reason and classification below is the kit's own output: the",
        "per-output verdicts of `refcla golden check`, the n/a reasons it derives from the",
        "declarations, the case flags and their notes, the outcomes of `refcla",
        "conformance` and the checks of `refcla golden stat`. The kit puts every",
        "difference from refcla's contract in one of three categories: *design difference*",
        "(a declared capability explains it: n/a with the reason), *convention* (it passes",
        "under another value of a named convention) or *unexplained* (a FAIL nothing",
        "declared explains: a bug candidate, with the case's hint). Raw results:",
        "`validation/peers/results/*.json`; rebuild this page from them with",
        "`python -m validation.peers.report --from-results`, rerun everything with",
        "`python -m validation.peers.report` (peers from the `peers` and `peers-torchrl` extras).",
        "",
        "## Peers",
        "",
        "| peer | version | status | declared to the kit | waiting for the kit |",
        "|---|---|---|---|---|",
    ]
    for r in results:
        status = r.get("status", "?")
        if status != "run":
            status += f": {r.get('reason', '')}"
        lines.append(
            f"| {r['peer']} | {r.get('peer_version', '—')} | {status} | "
            f"`{json.dumps(r.get('capabilities', {}), sort_keys=True)}` | "
            f"`{json.dumps(r.get('pending', {}), sort_keys=True)}` |"
        )
    lines += ["", "## Golden cases: verdict per unit and output", ""]
    if run:
        lines += [
            "| unit / output | " + " | ".join(r["peer"] for r in run) + " |",
            "|---|" + "---|" * len(run),
        ]
        rows: dict[tuple[str, str], dict[str, str]] = {}
        for r in run:
            rep = r.get("golden", {}).get("report", {})
            for unit, status in rep.get("units", {}).items():
                rows.setdefault((unit, ""), {})[r["peer"]] = status
                for out, o in rep.get("outputs", {}).get(unit, {}).items():
                    cell = f"{o['status']} {o['pass']}/{o['fail']}/{o['n/a']}"
                    rows.setdefault((unit, out), {})[r["peer"]] = cell
        for (unit, out), cells in sorted(rows.items()):
            label = f"{unit}" if not out else f"&nbsp;&nbsp;.{out}"
            row = [
                _cell(cells.get(r["peer"], "—").split(" ")[0])
                + (
                    " " + cells[r["peer"]].split(" ", 1)[1]
                    if " " in cells.get(r["peer"], "")
                    else ""
                )
                for r in run
            ]
            lines.append(f"| {label} | " + " | ".join(row) + " |")
        lines += [
            "",
            "Unit rows: pass / **FAIL** / n.a. / skip (no such method). Output rows: verdict",
            "and the counts of cases pass/fail/n.a.",
            "",
            "## Conformance properties",
            "",
            "| property | " + " | ".join(r["peer"] for r in run) + " |",
            "|---|" + "---|" * len(run),
        ]
        props = sorted({p for r in run for p in r.get("conformance", {}).get("properties", {})})
        for p in props:
            cells = [
                _cell(r.get("conformance", {}).get("properties", {}).get(p, {}).get("status", "—"))
                for r in run
            ]
            lines.append(f"| `{p}` | " + " | ".join(cells) + " |")
        lines += [
            "",
            "## Statistical mode",
            "",
            "| scenario / check | " + " | ".join(r["peer"] for r in run) + " |",
            "|---|" + "---|" * len(run),
        ]
        stat_rows: dict[tuple[str, str], dict[str, str]] = {}
        for r in run:
            for sc in r.get("statistical", {}).get("report", {}).get("scenarios", []):
                for check, v in sc.get("checks", {}).items():
                    stat_rows.setdefault((sc["name"], check), {})[r["peer"]] = v["status"]
        order = {"support": 0, "frequencies": 1, "weights": 2}
        for (name, check), cells in sorted(
            stat_rows.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 9))
        ):
            row = [_cell(cells.get(r["peer"], "—")) for r in run]
            lines.append(f"| {name} `.{check}` | " + " | ".join(row) + " |")
        lines.append("")
        for r in run:
            st = r.get("statistical", {})
            if st.get("status") != "run":
                lines.append(f"- {r['peer']}: {st.get('status', '?')}: `{st.get('reason', '')}`")
                continue
            said = "; ".join(st["report"].get("notes", []))
            lines.append(
                f"- {r['peer']}: `{st.get('command', '')}` (exit {st.get('exit_code')}, "
                f"{st.get('seconds')} s)" + (f"; the kit's notes: {said}" if said else "")
            )
    lines += ["", "## Every failure, as the kit reports it", ""]
    for r in run:
        lines += [f"### {r['peer']} {r.get('peer_version', '')}", ""]
        golden = r.get("golden", {})
        lines.append(
            f"`{golden.get('command', '')}` (exit {golden.get('exit_code')}): "
            f"{_summary(golden.get('report', {}))}"
        )
        lines.append("")
        if golden.get("error"):
            lines += [f"kit error: `{golden['error']}`", ""]
        pend = dict(r.get("pending") or {})
        for note in golden.get("report", {}).get("notes", []):
            lines += [f"- the kit's note: {note}"]
        if golden.get("report", {}).get("notes"):
            lines.append("")
        if pend:
            lines += [
                "Declared by the adapter but not yet expressible to the kit (so the failures"
                f" they explain still count): `{json.dumps(pend, sort_keys=True)}`.",
                "",
            ]
        groups: dict[tuple[str, str], dict[str, Any]] = {}
        for case in golden.get("report", {}).get("cases", []):
            if case.get("status") == "convention":
                g = groups.setdefault(
                    (case["unit"], "(convention)"),
                    {
                        "tcIds": [],
                        "first": {"detail": case.get("detail", "")},
                        "flags": set(),
                        "class": set(),
                    },
                )
                g["tcIds"].append(case["tcId"])
                g["flags"].update(case.get("flags", []))
                g["class"].add(
                    "convention: "
                    + ", ".join(f"{k}={v}" for k, v in sorted(case.get("passes_under", {}).items()))
                )
                continue
            if case.get("status") not in ("fail", "error"):
                continue
            outs = case.get("outputs") or {}
            failing = {k: v for k, v in outs.items() if v.get("status") == "fail"}
            if case.get("status") == "error" or not failing:
                failing = {"(case)": {"status": case["status"], "detail": case.get("detail", "")}}
            for name, v in failing.items():
                g = groups.setdefault(
                    (case["unit"], name), {"tcIds": [], "first": v, "flags": set(), "class": set()}
                )
                g["tcIds"].append(case["tcId"])
                g["flags"].update(case.get("flags", []))
                g["class"].add(_classify(v) if name != "(case)" else case.get("category", ""))
        for (unit, name), g in sorted(groups.items()):
            first = g["first"]
            lines.append(
                f"- `{unit}` `{name}` fails in tcId {', '.join(map(str, g['tcIds']))}; first: "
                f"`{first.get('detail', '')}` — **{'; '.join(sorted(g['class']))}**"
            )
            hint = "; ".join(f"*{f}*: {notes.get(unit, {}).get(f, '')}" for f in sorted(g["flags"]))
            if hint:
                lines.append(f"  - the kit's hint (the flags of those cases): {hint}")
        explained = _design_differences(golden.get("report", {}))
        if explained:
            lines += ["", "Design differences the kit derived from the declarations:", ""]
            lines += [f"- {line}" for line in explained]
        conf = r.get("conformance", {})
        if conf.get("command"):
            lines += ["", f"`{conf['command']}`: {conf.get('summary', '')}", ""]
        else:
            lines += ["", f"`refcla conformance`: {conf.get('summary', '')}{NO_CONFORMANCE}", ""]
        for p, v in sorted(conf.get("properties", {}).items()):
            if v["status"] in ("fail", "error"):
                lines.append(f"- `{p}`: {v['status']}: `{v['message']}` — **unexplained**")
            elif v["status"] == "convention":
                lines.append(f"- `{p}`: `{v['message']}` — **convention**")
        st = r.get("statistical", {}).get("report", {})
        for sc in st.get("scenarios", []):
            for check, v in sc.get("checks", {}).items():
                if v["status"] in ("fail", "error"):
                    lines.append(
                        f"- statistical `{sc['name']}` `.{check}`: {v['status']}: "
                        f"`{v['detail']}` — **{v.get('category', 'unexplained')}**"
                    )
        for rep in conf.get("reproduce", []):
            lines.append(f"  - {rep}")
        lines.append("")
    lines += [
        "## The real bugs of issue 14: where the kit flags them",
        "",
        "| peer | bug | minimal reproduction | where the kit should flag it "
        "| the kit's verdict there |",
        "|---|---|---|---|---|",
    ]
    by_name = {r["peer"]: r for r in results}
    for bug in KNOWN_BUGS:
        r = by_name.get(bug["peer"], {})
        where = bug["where"]
        lines.append(
            f"| {bug['peer']} {r.get('peer_version', '')} | {bug['bug']} | `{bug['reproduce']}` | "
            f"{_where(where)} | {_verdict_at(r, where)} |"
        )
    lines.append("")
    return "\n".join(lines)


def _summary(rep: dict[str, Any]) -> str:
    c, o = rep.get("counts", {}), rep.get("output_counts", {})
    if not c:
        return "no report"
    cases = ", ".join(f"{v} {k.replace('n/a', 'n.a.')}" for k, v in c.items())
    outs = ", ".join(f"{v} {k.replace('n/a', 'n.a.')}" for k, v in o.items())
    return f"cases: {cases}; outputs: {outs}"


def _design_differences(rep: dict[str, Any]) -> list[str]:
    """One line per (unit, output, reason) the kit made n/a by a declared alternative."""
    seen: dict[tuple[str, str, str], list[int]] = {}
    for case in rep.get("cases", []):
        for name, v in (case.get("outputs") or {}).items():
            if v.get("detail", "").startswith("design difference:"):
                reason = v["detail"].split(";")[0]
                seen.setdefault((case["unit"], name, reason), []).append(case["tcId"])
    return [
        f"`{unit}` `{name}` in tcId {', '.join(map(str, ids))}: {reason}"
        for (unit, name, reason), ids in sorted(seen.items())
    ]


def _where(where: dict[str, Any]) -> str:
    if "property" in where:
        return f"conformance `{where['property']}`"
    if "scenario" in where:
        return f"statistical scenario `{where['scenario']}` check `{where['check']}`"
    return f"golden `{where['unit']}` tcId {where['tcId']} `{where['output']}`"


def _verdict_at(r: dict[str, Any], where: dict[str, Any]) -> str:
    if r.get("status") != "run":
        return f"{r.get('status', 'not run')}: {r.get('reason', '')}"
    if "property" in where:
        v = r.get("conformance", {}).get("properties", {}).get(where["property"], {})
        return f"{v.get('status', '—')} `{v.get('message', '')}`"
    if "scenario" in where:
        for sc in r.get("statistical", {}).get("report", {}).get("scenarios", []):
            if sc["name"] == where["scenario"]:
                v = sc["checks"].get(where["check"])
                if v is None:  # the kit stopped earlier in this scenario: say where and why
                    stop = next(iter(sc["checks"].items()), None)
                    if stop is None:
                        return "—"
                    name, v = stop
                    cat = f" **{v['category']}**" if v.get("category") else ""
                    return (
                        f"{v.get('status', '—')}{cat} `{v.get('detail', '')}` "
                        f"(at the {name} check: the {where['check']} check was not reached)"
                    )
                cat = f" **{v['category']}**" if v.get("category") else ""
                return f"{v.get('status', '—')}{cat} `{v.get('detail', '')}`"
        return "scenario not in the report"
    for case in r.get("golden", {}).get("report", {}).get("cases", []):
        if case["unit"] == where["unit"] and case["tcId"] == where["tcId"]:
            v = (case.get("outputs") or {}).get(where["output"])
            if v is None:
                cat = f" **{case['category']}**" if case.get("category") else ""
                return f"{case['status']}{cat} `{case.get('detail', '')}`"
            cat = f" **{v['category']}**" if v.get("category") else ""
            return f"{v['status']}{cat} `{v.get('detail', '')}`"
    return "case not in the report"


# ---------------------------------------------------------------------------- driver
def main(argv: list[str] | None = None) -> int:
    """Command line: run the peers (or only rebuild the page) and write ``docs/peers.md``."""
    ap = argparse.ArgumentParser(prog="python -m validation.peers.report", description=__doc__)
    ap.add_argument("--from-results", action="store_true", help="only rebuild the page")
    ap.add_argument("--peers", default=",".join(p.name for p in PEERS), help="comma-separated")
    ap.add_argument(
        "--python",
        action="append",
        default=[],
        metavar="PEER=PATH",
        help="the interpreter whose environment has PEER installed (default: this one)",
    )
    ap.add_argument(
        "--no-conformance",
        default="",
        metavar="PEERS",
        help="comma-separated peers whose conformance run is left out (recorded as not run)",
    )
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one)))
        return 0
    names = [n for n in args.peers.split(",") if n]
    unknown = sorted(set(names) - {p.name for p in PEERS})
    if unknown:
        ap.error(f"unknown peers {unknown}; known: {', '.join(p.name for p in PEERS)}")
    interpreters = dict(item.split("=", 1) for item in args.python)
    if not args.from_results:
        RESULTS.mkdir(parents=True, exist_ok=True)
        for name in names:
            skip = name in args.no_conformance.split(",")
            res = _run_in(interpreters.get(name, sys.executable), name, skip)
            (RESULTS / f"{name}.json").write_text(json.dumps(res, indent=1, sort_keys=True) + "\n")
            print(f"{name}: {res.get('status')}", file=sys.stderr)
    results = []
    for p in PEERS:
        path = RESULTS / f"{p.name}.json"
        if path.exists():
            results.append(json.loads(path.read_text()))
    PAGE.write_text(render(results))
    print(f"wrote {PAGE.relative_to(ROOT)} from {len(results)} results", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
