"""The golden files and the cross-check kit: shipped files verify, regenerate to the same
bytes, the reference adapter passes, the broken one is flagged, ``--exec`` works, and a
tampered, missing or unknown-version file fails loudly."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from refcla.golden.adapter import AdapterError, ExecClient, PythonClient, Skip, load_adapter
from refcla.golden.build import library_versions, platform_fingerprint
from refcla.golden.format import (
    SCHEMA_VERSION,
    GoldenFormatError,
    check_file,
    data_dir,
    decode,
    dumps,
    encode,
    load_schema,
    validate,
)
from refcla.golden.generate import GENERATORS, generate, regeneration_drift, shipped_platform
from refcla.golden.runner import compare, load_cases, run_cases
from refcla.golden.verify import check_adapter, verify, verify_manifest

BROKEN = "refcla.golden.adapters.broken:BrokenAdapter"
SHIPPED = sorted(p for p in data_dir().glob("*.json") if p.name != "MANIFEST.json")


def _doc(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


# --------------------------------------------------------------------------- shipped files


def test_every_generator_has_a_shipped_file_and_the_manifest_checks():
    files = verify_manifest()
    assert {p.stem for p in files} == set(GENERATORS)
    assert {p.name for p in files} == {p.name for p in SHIPPED}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_file_is_well_formed_and_says_it_is_generated(path):
    doc = _doc(path)
    check_file(doc, path.name)
    assert doc["generated_by"]["module"] == "refcla.golden.generate"
    assert "do not edit" in doc["generated_by"]["note"]
    assert set(doc["generator_versions"]) >= {"refcla", "numpy", "mujoco"}
    for ref in doc["paper_ref"]:
        assert ref.startswith(("Eq. (", "Alg. ", "Table I", "Fig. ", "Sec. ")), ref


def test_shipped_files_validate_with_jsonschema_too():
    jsonschema = pytest.importorskip("jsonschema")
    golden = jsonschema.Draft202012Validator(load_schema(SCHEMA_VERSION))
    for path in SHIPPED:
        errors = list(golden.iter_errors(_doc(path)))
        assert not errors, f"{path.name}: {errors[0].message}"
    manifest = jsonschema.Draft202012Validator(load_schema("manifest-v1.json"))
    assert not list(manifest.iter_errors(_doc(data_dir() / "MANIFEST.json")))


def test_refcla_passes_every_shipped_case():
    report = verify()
    assert report.ok, report.format_table()
    assert all(r.status == "pass" for r in report.results if not r.case.slow)
    assert len(report.results) == sum(_doc(p)["numberOfTests"] for p in SHIPPED)


SLOW = os.environ.get("REFCLA_GOLDEN_SLOW") == "1"
_SLOW_UNITS = {p.stem for p in SHIPPED if _doc(p).get("slow")}


def _shipped_versions() -> dict:
    stamps = {json.dumps(_doc(p)["generator_versions"], sort_keys=True) for p in SHIPPED}
    assert len(stamps) == 1, "the shipped files carry different generator_versions"
    return json.loads(stamps.pop())


def test_regenerating_reproduces_the_shipped_files(tmp_path):
    # The slow (end-to-end) file is regenerated only with REFCLA_GOLDEN_SLOW=1; otherwise
    # the shipped copy stands in for it, so that the manifest can be compared too. The
    # regeneration is stamped with the shipped versions, so that only content can differ.
    units = [u for u in GENERATORS if SLOW or u not in _SLOW_UNITS]
    for u in set(GENERATORS) - set(units):
        shutil.copy(data_dir() / f"{u}.json", tmp_path / f"{u}.json")
    shipped = _shipped_versions()
    generate(tmp_path, units, versions=shipped)
    extra = {p.name for p in tmp_path.iterdir()} - {p.name for p in data_dir().iterdir()}
    same_versions = library_versions() == shipped
    if os.environ.get("REFCLA_PINNED") == "1":  # .ci/run's pinned pass: bytes, not rounding
        assert same_versions, f"pinned install {library_versions()} != shipped {shipped}"
    # Another CPU (other SIMD paths, another OpenBLAS kernel) rounds matrix products apart
    # in the last bit: there, as under other versions, expected outputs within tolerance.
    same_platform = platform_fingerprint() == shipped_platform()
    drift = regeneration_drift(
        data_dir(), tmp_path, ran_with=library_versions(), same_platform=same_platform
    )
    strict = same_versions and same_platform
    allowed = {"identical"} if strict else {"identical", "within tolerance"}
    assert {name: v for name, v in drift.items() if v not in allowed} == {}
    if all(v == "identical" for v in drift.values()):
        assert not extra
        manifest = data_dir() / "MANIFEST.json"
        assert (tmp_path / "MANIFEST.json").read_bytes() == manifest.read_bytes()


def test_generated_powers_are_the_decimal_module_s_not_the_cpu_s():
    """The golden inputs' p**0.6 come from the decimal module (software arithmetic), so
    their bits do not depend on the CPU: NumPy's float64 ``**`` dispatches to CPU-specific
    SIMD code, and the masses of two sumtree cases generated on one machine differed in
    the last bit from a machine without AVX-512 (57 of 1,000 and 46 of 669 values)."""
    from decimal import Context, Decimal

    from refcla.golden.build import powers

    x = np.array([1e-6, 0.125, 0.3, 0.7677, 1.0, 1.4341952221169318, 3.5, 1e3])
    ctx = Context(prec=60)
    want = [float(ctx.power(Decimal(float(v)), Decimal("0.6"))) for v in x]
    got = powers(x, "0.6")
    assert got.dtype == np.float64 and got.shape == x.shape
    assert [v.hex() for v in got] == [v.hex() for v in want]
    # each is the float64 nearest to the exact power (within half an ulp of it)
    for v, g in zip(x, got, strict=True):
        exact = ctx.power(Decimal(float(v)), Decimal("0.6"))
        assert abs(Decimal(g) - exact) <= Decimal(np.spacing(g)) / 2
    with pytest.raises(ValueError, match="positive"):
        powers(np.array([0.5, 0.0]), "0.6")


def test_the_recorded_manifest_digest_is_what_generate_writes():
    # `refcla golden generate --out refcla/golden/data` rewrites _shipped.py; the shipped
    # module must be exactly that text for the shipped manifest (decision GK4).
    from refcla.golden.format import sha256_file
    from refcla.golden.generate import SHIPPED_MODULE, shipped_module_text

    digest = sha256_file(data_dir() / "MANIFEST.json")
    recorded = shipped_platform()
    assert SHIPPED_MODULE.read_text(encoding="utf-8") == shipped_module_text(digest, recorded)
    assert verify_manifest(expect_manifest_sha256=digest)
    with pytest.raises(GoldenFormatError, match="refcla golden generate --out"):
        verify_manifest(expect_manifest_sha256="0" * 64)


def test_the_platform_fingerprint_names_the_machine_simd_and_blas_kernel():
    """The fingerprint that decides whether regeneration must be byte-identical."""
    import platform

    here = platform_fingerprint()
    assert here == platform_fingerprint()  # a property of the machine, not of the call
    assert here.startswith(platform.machine() + "; NumPy CPU features: ")
    assert "; OpenBLAS core: " in here and not here.endswith("core: ")
    recorded = shipped_platform()
    assert recorded is None or recorded.count(";") == 2


@pytest.mark.parametrize("where", [None, "x86_64; short", "a; " + "FEATURE " * 40 + "; b"])
def test_the_shipped_module_records_the_platform_as_python_the_linters_accept(where):
    from refcla.golden.generate import shipped_module_text

    text = shipped_module_text("ab" * 32, where)
    space: dict = {}
    exec(compile(text, "_shipped.py", "exec"), space)  # our own generated source
    assert space["SHIPPED_PLATFORM"] == where
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "'" not in text.split('"""')[-1]  # double quotes, as ruff format writes them


def _toleranced_float_output() -> tuple[str, dict, int, int, str]:
    """A shipped case with a float tolerance and a float64 output: (file, doc, g, t, key)."""
    for path in SHIPPED:
        doc = _doc(path)
        for g, group in enumerate(doc["testGroups"]):
            for t, test in enumerate(group["tests"]):
                if test["rtol"] <= 0 or "npy" in json.dumps(test["expected"]):
                    continue
                for key, value in test["expected"].items():
                    if isinstance(value, dict) and value.get("dtype") == "float64":
                        return path.name, doc, g, t, key
    raise AssertionError("no shipped case with a float tolerance")


def test_regeneration_drift_tells_rounding_from_a_changed_generator(tmp_path):
    name, doc, g, t, key = _toleranced_float_output()
    new = tmp_path / "new"
    new.mkdir()
    test = doc["testGroups"][g]["tests"][t]
    original = test["expected"][key]
    x = decode(original)
    stamp = doc["generator_versions"]

    def drift(scale: float, versions: dict, same_platform: bool = True) -> str:
        doc["generator_versions"] = versions
        test["expected"][key] = encode(x + scale * (test["atol"] + test["rtol"] * np.abs(x)))
        (new / name).write_text(dumps(doc), encoding="utf-8")
        return regeneration_drift(data_dir(), new, same_platform=same_platform)[name]

    other = {**stamp, "numpy": "0.0.0"}
    # A rounding difference inside the tolerance, under other versions: accepted.
    assert drift(0.25, other) == "within tolerance"
    # The same difference under the same versions is a change of the generator...
    assert "versions and platform agree" in drift(0.25, stamp)
    # ... unless it ran on another platform (CPU features, BLAS kernel): rounding again.
    assert drift(0.25, stamp, same_platform=False) == "within tolerance"
    assert drift(4.0, stamp, same_platform=False).startswith("tcId ")
    # Outside the tolerance, or a changed input, is reported whatever the versions.
    assert drift(4.0, other).startswith("tcId ")
    test["comment"] += " (edited)"
    assert "case content differs" in drift(0.0, other)
    other_file = next(p.name for p in SHIPPED if p.name != name)
    assert regeneration_drift(data_dir(), new)[other_file] == "not regenerated"


@pytest.mark.slow
@pytest.mark.skipif(not SLOW, reason="set REFCLA_GOLDEN_SLOW=1 (and OPENBLAS_NUM_THREADS=1)")
def test_end_to_end_regression():
    from refcla.golden.verify import _not_reproducible_here

    if any(_not_reproducible_here(data_dir() / f"{u}.json") for u in _SLOW_UNITS):
        pytest.skip("the bit-exact run was generated with other versions or on another platform")
    report = verify(units=sorted(_SLOW_UNITS), include_slow=True)
    assert report.ok, report.format_table()
    assert report.counts()["pass"] == len(report.results) >= 1


@pytest.mark.parametrize("apart", ["platform", "versions"])
def test_the_bit_exact_run_is_n_a_with_its_reason_on_another_platform(monkeypatch, apart):
    """On a CPU other than the one that generated it, or under other library versions,
    the slow bit-exact training case is n/a and says why, instead of an unexplained FAIL;
    it is not run (so this test is fast). The other cases still run and pass."""
    from refcla.golden import build

    stamp = _shipped_versions()
    if apart == "platform":  # the shipped versions, another machine
        monkeypatch.setattr(build, "library_versions", lambda: dict(stamp))
        monkeypatch.setattr(build, "platform_fingerprint", lambda: "another machine")
        why = ("another platform", "here: another machine")
    else:  # this machine, other versions
        other = {**stamp, "mujoco": "0.0.1"}
        monkeypatch.setattr(build, "library_versions", lambda: dict(other))
        why = ("bit-exact training run: generated with", "'mujoco': '0.0.1'")
    report = verify(units=sorted(_SLOW_UNITS | {"sumtree"}), include_slow=True)
    slow = [r for r in report.results if r.case.slow]
    assert slow and all(r.status == "n/a" for r in slow)
    assert all(all(w in r.detail for w in why) for r in slow), [r.detail for r in slow]
    others = [r for r in report.results if not r.case.slow]
    assert others and all(r.status == "pass" for r in others)
    assert report.ok


# --------------------------------------------------------------------------- adapters


def test_broken_adapter_is_flagged_exactly_where_its_bugs_are():
    report = check_adapter(adapter=BROKEN)
    assert not report.ok
    status = report.unit_status()
    for unit in ("sumtree", "sampling", "classification_swap", "worked_example"):
        assert status[unit] == "FAIL", unit
    for unit in ("beta", "replacement", "segmentation", "segment_table", "lifetimes"):
        assert status[unit] == "pass", unit
    flagged = {f for r in report.failures() for f in r.case.flags}
    assert {"LastLeaf", "FrozenSkip"} <= flagged
    table = report.format_table()
    assert "FAIL" in table and "first difference" in table and "(exact)" in table


class _Partial:
    """Implements one method; everything else must be reported as skipped."""

    def beta_schedule(self, start, increment, end, n_batches):
        return {"beta": np.minimum(end, start + increment * np.asarray(n_batches))}

    def sumtree(self, **kwargs):
        raise NotImplementedError("not ported yet")


def test_unimplemented_methods_are_skipped_not_failed():
    client = PythonClient(_Partial(), name="partial")
    report = run_cases(client, load_cases([data_dir() / "beta.json", data_dir() / "sumtree.json"]))
    status = report.unit_status()
    assert status == {"beta": "pass", "sumtree": "skip"}
    assert report.ok
    assert "not ported yet" in report.format_table()


_EXEC_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from refcla.golden.format import decode

    for line in sys.stdin:
        req = json.loads(line)
        rid, method, inp = req["id"], req["method"], decode(req["inputs"])
        if method == "sumtree":
            leaves = np.zeros(inp["capacity"])
            live = np.zeros(inp["capacity"], dtype=bool)
            for i, v in zip(inp["set_indices"], inp["set_values"]):
                leaves[i], live[i] = v, True
            for a, b in zip(inp.get("swap_a", ()), inp.get("swap_b", ())):
                leaves[[a, b]], live[[a, b]] = leaves[[b, a]], live[[b, a]]
            masked = np.where(live, leaves, np.inf)
            cum = np.cumsum(leaves)
            idx = np.searchsorted(cum, inp["queries"], side="right")
            last = int(np.nonzero(leaves)[0][-1])
            idx = np.minimum(idx, last)
            out = {"leaves": [float(x) for x in leaves],
                   "total": {"f64": float(cum[-1]).hex(), "dec": repr(float(cum[-1]))},
                   "indices": idx.tolist(), "min": float(masked.min()),
                   "argmin": int(np.argmin(masked))}
            print(json.dumps({"id": rid, "outputs": out}), flush=True)
        elif method == "beta_schedule":
            n = np.asarray(inp["n_batches"])
            b = np.minimum(inp["end"], inp["start"] + inp["increment"] * n)
            print(json.dumps({"id": rid, "outputs": {"beta": b.tolist()}}), flush=True)
        else:
            print(json.dumps({"id": rid, "skip": "only sumtree and beta here"}), flush=True)
    """
)


def test_exec_protocol_with_a_python_subprocess(tmp_path):
    script = tmp_path / "port.py"
    script.write_text(_EXEC_SCRIPT)
    report = check_adapter(exec_cmd=f"{sys.executable} {script}")
    status = report.unit_status()
    assert status["sumtree"] == "pass", report.format_table()
    assert status["beta"] == "pass", report.format_table()
    assert status["segmentation"] == "skip"
    assert report.ok


def test_exec_protocol_errors_are_loud(tmp_path):
    script = tmp_path / "bad.py"
    script.write_text("import sys\nfor line in sys.stdin:\n    print('not json', flush=True)\n")
    with ExecClient(f"{sys.executable} {script}") as client:
        with pytest.raises(AdapterError, match="not JSON"):
            client.call("beta_schedule", {"start": 0.4})
    script.write_text("import sys\nsys.stdin.readline()\n")
    with ExecClient(f"{sys.executable} {script}") as client:
        with pytest.raises(AdapterError, match="exited"):
            client.call("beta_schedule", {"start": 0.4})
    report = check_adapter(exec_cmd=f"{sys.executable} {script}", units=["beta"])
    assert not report.ok and report.counts()["error"] >= 1


def test_load_adapter_rejects_bad_specs():
    with pytest.raises(AdapterError, match="MODULE:OBJECT"):
        load_adapter("no_colon")
    with pytest.raises(AdapterError, match="cannot import"):
        load_adapter("refcla.no_such_module:X")
    with pytest.raises(AdapterError, match="no attribute"):
        load_adapter("refcla.golden.adapters.broken:Nope")
    assert type(load_adapter(BROKEN)).__name__ == "BrokenAdapter"


def test_python_client_skips_missing_methods():
    with pytest.raises(Skip):
        PythonClient(object()).call("sumtree", {})


# --------------------------------------------------------------------------- failing loudly


def _copy_data(tmp_path: Path) -> Path:
    folder = tmp_path / "data"
    shutil.copytree(data_dir(), folder)
    return folder


def test_a_tampered_file_fails_the_manifest(tmp_path):
    folder = _copy_data(tmp_path)
    path = folder / "beta.json"
    path.write_text(path.read_text().replace('"0.4"', '"0.40"', 1))
    with pytest.raises(GoldenFormatError, match="sha256"):
        verify_manifest(folder)


def test_a_missing_or_unlisted_file_fails(tmp_path):
    folder = _copy_data(tmp_path)
    (folder / "lifetimes.json").unlink()
    with pytest.raises(GoldenFormatError, match="missing"):
        verify_manifest(folder)
    folder = _copy_data(tmp_path / "b")
    shutil.copy(folder / "beta.json", folder / "extra.json")
    with pytest.raises(GoldenFormatError, match="not listed"):
        verify_manifest(folder)
    (folder / "MANIFEST.json").unlink()
    with pytest.raises(GoldenFormatError, match="missing manifest"):
        verify_manifest(folder)


def test_an_unknown_schema_version_is_rejected():
    doc = _doc(data_dir() / "beta.json")
    doc["schema"] = "golden-v3.json"
    with pytest.raises(GoldenFormatError, match="unknown schema version"):
        check_file(doc, "beta.json")


def test_schema_violations_and_unexplained_flags_are_rejected():
    doc = _doc(data_dir() / "beta.json")
    bad = json.loads(json.dumps(doc))
    bad["testGroups"][0]["tests"][0]["flags"].append("Unexplained")
    with pytest.raises(GoldenFormatError, match="not in notes"):
        check_file(bad, "x")
    bad = json.loads(json.dumps(doc))
    del bad["testGroups"][0]["tests"][0]["tcId"]
    with pytest.raises(GoldenFormatError, match="tcId"):
        check_file(bad, "x")
    bad = json.loads(json.dumps(doc))
    bad["testGroups"][0]["tests"][0]["expected"]["beta"]["hex"][0] = "0.4"
    with pytest.raises(GoldenFormatError, match="schema violations"):
        check_file(bad, "x")
    lifetimes = _doc(data_dir() / "lifetimes.json")
    lifetimes["testGroups"][0]["tests"][0]["rtol"] = 1e-9
    with pytest.raises(GoldenFormatError, match="integer-only"):
        check_file(lifetimes, "x")


def test_a_changed_expectation_fails_verification(tmp_path):
    folder = _copy_data(tmp_path)
    doc = _doc(folder / "replacement.json")
    doc["testGroups"][0]["tests"][3]["expected"]["addresses"]["data"][3] = 2
    (folder / "replacement.json").write_text(dumps(doc))
    from refcla.golden.generate import build_manifest

    (folder / "MANIFEST.json").write_text(dumps(build_manifest(folder)))
    report = verify(folder, units=["replacement"])
    assert not report.ok
    assert "addresses[3]: expected 2, got 0" in report.format_table()


# --------------------------------------------------------------------------- format


_finite_or_not = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [0.0, -0.0, 5e-324, -5e-324, math.inf, -math.inf, 1.0 - 2.0**-53]
)


@given(st.lists(_finite_or_not, max_size=6), st.lists(st.integers(-(2**62), 2**62), max_size=6))
def test_encode_decode_round_trips_bit_for_bit(xs, ns):
    value = {
        "f": np.array(xs, dtype=np.float64),
        "i": np.array(ns, dtype=np.int64),
        "s": xs[0] if xs else 1.5,
        "nest": [{"b": np.array([True, False])}],
    }
    text = dumps(encode(value))
    back = decode(json.loads(text))
    # Bit for bit, except that every NaN reads back as the one quiet NaN.
    nan = np.isnan(value["f"])
    np.testing.assert_array_equal(np.isnan(back["f"]), nan)
    assert back["f"][~nan].tobytes() == value["f"][~nan].tobytes()
    np.testing.assert_array_equal(back["i"], value["i"])
    if xs and not math.isnan(xs[0]):
        assert np.float64(back["s"]).tobytes() == np.float64(xs[0]).tobytes()
    assert back["nest"][0]["b"].tolist() == [True, False]
    assert dumps(encode(back)) == text
    schema = load_schema(SCHEMA_VERSION)
    assert not validate(json.loads(text)["f"], schema["$defs"]["array"], schema)
    assert validate(
        {"dtype": "float64", "shape": [1], "hex": ["1.0"], "dec": ["1"]},
        schema["$defs"]["array"],
        schema,
    )


def test_compare_reports_the_first_difference_with_its_tolerance():
    exp = {"a": np.array([1, 2, 3]), "x": 1.0, "w": np.array([[1.0, 2.0], [3.0, 4.0]])}
    assert (
        compare(exp, {"a": [1, 2, 3], "x": 1.0 + 1e-13, "w": exp["w"] * (1 + 1e-13)}, 0.0, 1e-12)
        is None
    )
    m = compare(exp, {"a": [1, 2, 4], "x": 1.0, "w": exp["w"]}, 0.0, 1e-12)
    assert m.path == "a[2]" and m.expected == 3 and m.actual == 4 and m.atol == 0
    m = compare(exp, {"a": [1, 2, 3], "x": 1.0, "w": [[1.0, 2.0], [3.1, 4.0]]}, 0.0, 1e-12)
    assert m.path == "w[1,0]" and "rtol=1e-12" in m.describe()
    assert compare(exp, {"a": [1, 2, 3], "x": 1.0}, 0, 0).reason == "missing output"
    assert "shape" in compare(exp, {"a": [1, 2], "x": 1.0, "w": exp["w"]}, 0, 0).reason
    assert compare({"v": math.nan}, {"v": float("nan")}, 0, 0) is None
    assert compare({"v": math.inf}, {"v": 1e308}, 1e300, 1.0) is not None
    assert compare({"v": 1.0}, {"v": 1.0 + 2**-52}, 0, 0) is not None
    assert compare({"s": ["swapped"]}, {"s": ["self"]}, 0, 0).path == "s[0]"


def test_case_flags_name_known_bugs():
    flags = {f for c in load_cases() for f in c.flags}
    for bug in (
        "LastLeaf",
        "NonPowerOfTwo",
        "QueryAtTotalMinusUlp",
        "ZeroLeaf",
        "NewItemMaxPriority",
        "ISWeightMass",
        "Cap",
        "InBatchMoved",
        "FrozenSkip",
        "TiesOldestFirst",
        "EmptySegment",
        "PhiBelowOne",
    ):
        assert bug in flags, bug


# --------------------------------------------------------------------------- CLI


def _parser():
    import argparse

    from refcla.golden.cli import add_conformance_parser, add_golden_parser

    parser = argparse.ArgumentParser(prog="refcla")
    sub = parser.add_subparsers(dest="command")
    add_golden_parser(sub)
    add_conformance_parser(sub)
    return parser


def test_cli_parsers_import_nothing_heavy():
    code = (
        "import sys, argparse; from refcla.golden.cli import add_golden_parser, "
        "add_conformance_parser; p = argparse.ArgumentParser(); s = p.add_subparsers(); "
        "add_golden_parser(s); add_conformance_parser(s); p.format_help();"
        "print(','.join(m for m in ('numpy', 'numba', 'mujoco', 'dm_control', 'pytest') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_cli_verify_generate_and_check(tmp_path, capsys):
    parser = _parser()
    args = parser.parse_args(["golden", "verify", "--units", "beta,lifetimes"])
    assert args.func(args) == 0
    assert "2 passed" not in capsys.readouterr().out  # 8 cases: 3 beta + 5 lifetimes
    args = parser.parse_args(["golden", "generate", "--out", str(tmp_path), "--units", "beta"])
    assert args.func(args) == 0
    assert "wrote beta.json" in capsys.readouterr().out
    # Same case content as the shipped file; only the version stamp may differ.
    fresh, shipped = _doc(tmp_path / "beta.json"), _doc(data_dir() / "beta.json")
    assert fresh.pop("generator_versions") == library_versions()
    shipped.pop("generator_versions")
    assert fresh == shipped
    args = parser.parse_args(
        ["golden", "check", "--adapter", BROKEN, "--units", "sumtree", "--json"]
    )
    assert args.func(args) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["units"] == {"sumtree": "FAIL"}
    args = parser.parse_args(["golden", "check", "--adapter", "nope:X"])
    assert args.func(args) == 1
    assert "FAILED" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args(["golden", "check"])


# --------------------------------------------------------------------------- docs


def _python_blocks(path: Path) -> list[str]:
    text = path.read_text(encoding="utf-8")
    return [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]


DOC = Path(__file__).resolve().parents[1] / "docs" / "cross-check.md"


def test_the_walkthrough_adapter_is_short_and_passes(tmp_path, monkeypatch):
    adapter_src, responder_src = _python_blocks(DOC)[:2]
    assert len(adapter_src.strip().splitlines()) < 50
    (tmp_path / "myport.py").write_text(adapter_src)
    monkeypatch.syspath_prepend(str(tmp_path))
    report = check_adapter(adapter="myport:MyPort", units=["sumtree", "sampling", "beta"])
    assert report.ok and report.counts()["skip"] == 0, report.format_table()
    (tmp_path / "responder.py").write_text(responder_src)
    report = check_adapter(
        exec_cmd=f"{sys.executable} {tmp_path / 'responder.py'}", units=["beta", "sumtree"]
    )
    assert report.unit_status() == {"beta": "pass", "sumtree": "skip"}


def test_method_catalogue_matches_the_shipped_cases():
    from refcla.golden.adapter import METHODS
    from refcla.golden.adapters.refcla_adapter import RefclaAdapter

    for case in load_cases():
        assert case.method in METHODS, case.method
        _unit, inputs, outputs = METHODS[case.method]
        assert set(case.inputs) <= set(inputs), (case.file, case.tc_id)
        assert set(case.expected) <= set(outputs), (case.file, case.tc_id)
    for method in METHODS:
        assert callable(getattr(RefclaAdapter, method)), method


def test_the_method_reference_names_every_input_and_output_of_every_method():
    """docs/cross-check.md defines the protocol itself, not by pointing at docstrings."""
    from refcla.golden.adapter import METHODS, NESTED_OUTPUTS

    text = DOC.read_text(encoding="utf-8")
    ref = text.split("## Method reference", 1)[1]
    sections = {s.split("`", 2)[1]: s for s in ref.split("\n### ")[1:]}
    assert set(sections) == set(METHODS)
    for method, (_unit, inputs, outputs) in METHODS.items():
        body = sections[method]
        for name in (*inputs, *outputs):
            assert f"`{name}" in body or f".{name}`" in body, (method, name)
        for key, subs in NESTED_OUTPUTS.get(method, {}).items():
            for sub in subs:
                assert f"`{key}[t].{sub}`" in body, (method, sub)
    assert "refcla_adapter.py" not in ref and "docstring" not in ref
    assert "until the lead wires" not in (DOC.parent / "golden-format.md").read_text()
