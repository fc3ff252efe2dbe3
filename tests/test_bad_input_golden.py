"""The golden files and the cross-check kit under bad input.

Every case asserts the exact error class (or exit code), a one-line message that names
the file or the argument, and that nothing on disk changed (names and bytes of the
folder, before and after). The ``--exec`` cases use tiny drivers written to ``tmp_path``
that hang, crash or answer late; none needs NumPy, so they start in milliseconds.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from refcla.cli import main
from refcla.golden._shipped import SHIPPED_MANIFEST_SHA256
from refcla.golden.adapter import AdapterError, ExecClient
from refcla.golden.format import GoldenFormatError, check_file, data_dir, dumps, read_json
from refcla.golden.generate import build_manifest
from refcla.golden.runner import load_cases
from refcla.golden.verify import check_adapter, verify, verify_manifest

# --------------------------------------------------------------------------- helpers


def _snapshot(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` (relative) with its bytes; None for a folder."""
    out: dict[str, bytes | None] = {}
    for path in sorted(root.rglob("*")):
        out[str(path.relative_to(root))] = None if path.is_dir() else path.read_bytes()
    return out


def _copy(tmp_path: Path) -> Path:
    folder = tmp_path / "data"
    shutil.copytree(data_dir(), folder)
    return folder


def _rehash(folder: Path) -> None:
    (folder / "MANIFEST.json").write_text(dumps(build_manifest(folder)), encoding="utf-8")


def _doc(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def _one_line(text: str) -> str:
    text = text.strip()
    assert "\n" not in text, text
    assert "Traceback" not in text, text
    return text


def _fails(folder: Path, cls: type[BaseException], *needles: str) -> str:
    """``verify(folder)`` raises exactly ``cls`` with a one-line message holding needles."""
    before = _snapshot(folder)
    with pytest.raises(cls) as info:
        verify(folder)
    assert type(info.value) is cls
    message = _one_line(str(info.value))
    for needle in needles:
        assert needle in message, message
    assert _snapshot(folder) == before
    return message


# --------------------------------------------------------------------------- the files


def test_a_truncated_case_file_names_the_file_line_and_column(tmp_path):
    folder = _copy(tmp_path)
    path = folder / "beta.json"
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])
    _rehash(folder)
    _fails(folder, GoldenFormatError, "beta.json: invalid JSON at line ", " column ")


def test_extra_data_in_the_manifest_names_the_manifest(tmp_path):
    folder = _copy(tmp_path)
    manifest = folder / "MANIFEST.json"
    manifest.write_bytes(manifest.read_bytes() + b"{}\n")
    message = _fails(folder, GoldenFormatError, "MANIFEST.json: invalid JSON at line ")
    assert "Extra data" in message


def test_a_case_file_that_is_not_utf8(tmp_path):
    folder = _copy(tmp_path)
    path = folder / "noise.json"
    path.write_bytes(path.read_bytes().replace(b'"comment"', b'"comm\xe9nt"', 1))
    _rehash(folder)
    _fails(folder, GoldenFormatError, "noise.json: not UTF-8", "offset")


def test_an_empty_case_file(tmp_path):
    folder = _copy(tmp_path)
    (folder / "beta.json").write_bytes(b"")
    _fails(folder, GoldenFormatError, "data/beta.json: sha256 ")  # the manifest first
    _rehash(folder)  # a manifest cannot list an empty file (bytes >= 1) ...
    _fails(folder, GoldenFormatError, "MANIFEST.json: schema violations (1)", "bytes")
    before = _snapshot(folder)
    with pytest.raises(GoldenFormatError, match=r"^beta.json: empty file$"):
        list(load_cases([folder / "beta.json"]))  # ... and the reader names it too
    assert _snapshot(folder) == before


def test_a_directory_in_place_of_a_case_file_or_the_manifest(tmp_path):
    folder = _copy(tmp_path)
    (folder / "beta.json").unlink()
    (folder / "beta.json").mkdir()
    _fails(folder, GoldenFormatError, "beta.json: is a directory")
    folder = _copy(tmp_path / "b")
    (folder / "MANIFEST.json").unlink()
    (folder / "MANIFEST.json").mkdir()
    _fails(folder, GoldenFormatError, "MANIFEST.json: is a directory")


def test_a_manifest_that_is_not_an_object(tmp_path):
    folder = _copy(tmp_path)
    (folder / "MANIFEST.json").write_text("[1, 2]\n", encoding="utf-8")
    _fails(folder, GoldenFormatError, "MANIFEST.json: not a JSON object")


def test_a_wrong_schema_version_with_a_rehashed_manifest(tmp_path):
    folder = _copy(tmp_path)
    path = folder / "beta.json"
    doc = _doc(path)
    doc["schema"] = "golden-v9.json"
    path.write_text(dumps(doc), encoding="utf-8")
    _rehash(folder)
    _fails(folder, GoldenFormatError, "beta.json: unknown schema version 'golden-v9.json'")


def test_a_float_given_for_an_integer_output(tmp_path):
    folder = _copy(tmp_path)
    path = folder / "replacement.json"
    doc = _doc(path)
    doc["testGroups"][0]["tests"][0]["expected"]["addresses"]["data"][0] = 0.5
    path.write_text(dumps(doc), encoding="utf-8")
    _rehash(folder)
    _fails(folder, GoldenFormatError, "replacement.json: ", "schema violation", "addresses")


def _with_sidecar(tmp_path: Path) -> tuple[Path, Path]:
    """A copy of the data whose first beta expectation lives in a sidecar ``.npy``."""
    folder = _copy(tmp_path)
    path = folder / "beta.json"
    doc = _doc(path)
    expected = doc["testGroups"][0]["tests"][0]["expected"]
    beta = np.array([float.fromhex(h) for h in expected["beta"]["hex"]])
    npy = folder / "beta-side.npy"
    np.save(npy, beta, allow_pickle=False)
    import hashlib

    expected["beta"] = {
        "dtype": "float64",
        "shape": list(beta.shape),
        "npy": npy.name,
        "sha256": hashlib.sha256(npy.read_bytes()).hexdigest(),
    }
    path.write_text(dumps(doc), encoding="utf-8")
    _rehash(folder)
    assert verify(folder, units=["beta"]).ok  # the sidecar form itself is fine
    return folder, npy


def test_a_missing_sidecar_names_the_case_file_and_the_sidecar(tmp_path):
    folder, npy = _with_sidecar(tmp_path)
    npy.unlink()
    _rehash(folder)  # the manifest no longer lists it: the reader must still notice
    _fails(folder, GoldenFormatError, "beta.json: tcId 1:", "missing sidecar file beta-side.npy")


def test_a_sidecar_hash_mismatch(tmp_path):
    folder, npy = _with_sidecar(tmp_path)
    blob = bytearray(npy.read_bytes())
    blob[-1] ^= 1
    npy.write_bytes(bytes(blob))
    _rehash(folder)
    _fails(folder, GoldenFormatError, "beta.json: tcId 1:", "sidecar beta-side.npy: sha256")


def _first_float_array(doc: dict) -> tuple[int, dict, str]:
    for group in doc["testGroups"]:
        for test in group["tests"]:
            for key, value in test["expected"].items():
                if isinstance(value, dict) and value.get("dtype") == "float64" and value["dec"]:
                    return test["tcId"], value, key
    raise AssertionError("no float array")


def test_a_dec_string_that_disagrees_with_its_hex(tmp_path):
    folder = _copy(tmp_path)
    path = folder / "sampling.json"
    doc = _doc(path)
    tc, value, key = _first_float_array(doc)
    value["dec"][1] = repr(float(value["dec"][1]) * 1.5 + 1.0)
    path.write_text(dumps(doc), encoding="utf-8")
    _rehash(folder)
    _fails(folder, GoldenFormatError, f"sampling.json: tcId {tc}: expected.{key}[1]: dec ")


def test_dec_and_hex_checks_cover_scalars_lengths_nan_and_signed_zero():
    doc = _doc(data_dir() / "beta.json")
    bad = json.loads(json.dumps(doc))
    target = bad["testGroups"][0]["tests"][0]["expected"]["beta"]
    target["dec"] = target["dec"][:-1]
    with pytest.raises(GoldenFormatError, match=r"beta.json: tcId 1: expected.beta: 9 dec"):
        check_file(bad, "beta.json")
    ok = json.loads(json.dumps(doc))
    target = ok["testGroups"][0]["tests"][0]["expected"]["beta"]
    target["hex"][:2] = ["nan", "-0x0.0p+0"]
    target["dec"][:2] = ["nan", "-0.0"]
    check_file(ok, "beta.json")  # NaN matches NaN, -0.0 matches -0.0
    target["dec"][1] = "0.0"
    with pytest.raises(GoldenFormatError, match=r"expected.beta\[1\]: dec '0.0'"):
        check_file(ok, "beta.json")
    bad = json.loads(json.dumps(doc))
    bad["testGroups"][0]["tests"][0]["inputs"]["start"]["dec"] = "0.41"
    with pytest.raises(GoldenFormatError, match=r"beta.json: tcId 1: inputs.start: dec '0.41'"):
        check_file(bad, "beta.json")
    bad = json.loads(json.dumps(doc))
    bad["testGroups"][0]["parameters"]["x"] = {"f64": "0x1.0000000000000p+0", "dec": "2"}
    with pytest.raises(GoldenFormatError, match=r"group 1: parameters.x: dec '2'"):
        check_file(bad, "beta.json")
    for text in ("one", " 1.0", "1_0", "+1.0", "0x1p+0", "Infinity"):
        bad["testGroups"][0]["parameters"]["x"] = {"f64": "0x1.0000000000000p+0", "dec": text}
        needle = re.escape(f"parameters.x: dec '{text}' is not a number")
        with pytest.raises(GoldenFormatError, match=needle):
            check_file(bad, "beta.json")


def _loosen_and_break(folder: Path) -> str:
    """Loosen a float case's rtol, put a wrong value inside it, re-hash: return the unit."""
    for path in sorted(folder.glob("*.json")):
        if path.name == "MANIFEST.json" or _doc(path).get("slow"):
            continue
        doc = _doc(path)
        for group in doc["testGroups"]:
            for test in group["tests"]:
                for value in test["expected"].values():
                    if isinstance(value, dict) and value.get("dtype") == "float64":
                        x = float.fromhex(value["hex"][0])
                        if x == 0 or test["rtol"] <= 0:
                            continue
                        test["rtol"] = 1e-2
                        wrong = x * (1 + 1e-3)
                        value["hex"][0], value["dec"][0] = wrong.hex(), repr(wrong)
                        path.write_text(dumps(doc), encoding="utf-8")
                        _rehash(folder)
                        return path.stem
    raise AssertionError("no float case to loosen")


def test_loosened_tolerance_with_a_rehashed_manifest_is_caught_against_the_build(
    tmp_path, monkeypatch, capsys
):
    folder = _copy(tmp_path)
    unit = _loosen_and_break(folder)
    before = _snapshot(folder)
    # As a user-given folder it vouches for itself, and the report says so.
    report = verify(folder, units=[unit])
    assert report.ok
    assert any("not checked against" in note for note in report.notes)
    assert "not checked against" in report.format_table()
    # Checked against the digest refcla was built with, it fails before any case runs.
    with pytest.raises(GoldenFormatError) as info:
        verify_manifest(folder, expect_manifest_sha256=SHIPPED_MANIFEST_SHA256)
    message = _one_line(str(info.value))
    assert message.startswith("MANIFEST.json: sha256 ")
    assert "refcla golden generate --out refcla/golden/data" in message
    # The same through the CLI, as if these were the installed package's files.
    monkeypatch.setattr("refcla.golden.verify.data_dir", lambda: folder)
    assert main(["golden", "verify", "--units", unit]) == 1
    err = _one_line(capsys.readouterr().err)
    assert "GoldenFormatError: MANIFEST.json: sha256" in err
    assert _snapshot(folder) == before


def test_the_shipped_manifest_matches_the_recorded_digest():
    import hashlib

    digest = hashlib.sha256((data_dir() / "MANIFEST.json").read_bytes()).hexdigest()
    assert digest == SHIPPED_MANIFEST_SHA256
    assert verify(units=["beta"]).notes == []


def test_read_json_names_the_file_for_every_failure(tmp_path):
    cases = {
        "trunc.json": (b'{"a": [1, 2', "trunc.json: invalid JSON at line 1 column"),
        "latin.json": (b'{"a": "\xff"}', "latin.json: not UTF-8"),
        "empty.json": (b"", "empty.json: empty file"),
        "blank.json": (b"  \n", "blank.json: empty file"),
    }
    for name, (blob, _) in cases.items():
        (tmp_path / name).write_bytes(blob)
    (tmp_path / "dir.json").mkdir()
    before = _snapshot(tmp_path)
    for name, (_, needle) in cases.items():
        with pytest.raises(GoldenFormatError) as info:
            read_json(tmp_path / name)
        assert _one_line(str(info.value)).startswith(needle), info.value
    with pytest.raises(GoldenFormatError, match="dir.json: is a directory"):
        read_json(tmp_path / "dir.json")
    with pytest.raises(GoldenFormatError, match="gone.json: no such file"):
        read_json(tmp_path / "gone.json")
    with pytest.raises(GoldenFormatError, match="trunc.json: invalid JSON"):
        list(load_cases([tmp_path / "trunc.json"]))
    assert _snapshot(tmp_path) == before


# --------------------------------------------------------------------------- the CLI


def test_generate_into_a_regular_file_fails_naming_the_path(tmp_path, capsys):
    target = tmp_path / "not-a-folder"
    target.write_text("keep me\n")
    before = _snapshot(tmp_path)
    assert main(["golden", "generate", "--out", str(target), "--units", "beta"]) == 2
    err = _one_line(capsys.readouterr().err)
    assert str(target) in err and "not a folder" in err
    assert _snapshot(tmp_path) == before
    from refcla.golden.generate import generate

    with pytest.raises(ValueError, match="not a folder"):
        generate(target / "sub", ["beta"])
    assert _snapshot(tmp_path) == before


def test_generate_with_an_unknown_unit_creates_nothing(tmp_path, capsys):
    before = _snapshot(tmp_path)
    assert main(["golden", "generate", "--out", str(tmp_path / "new"), "--units", "nope"]) == 2
    err = _one_line(capsys.readouterr().err)
    assert "unknown units ['nope']" in err
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "abc"])
def test_timeout_must_be_a_positive_number_of_seconds(value, tmp_path, capsys):
    before = _snapshot(tmp_path)
    try:  # argparse's usage error: main() returns 2, or argparse's SystemExit(2) escapes
        code = main(["golden", "check", "--exec", "true", "--timeout", value])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert "argument --timeout" in err and value in err
    with pytest.raises(ValueError, match="timeout"):
        ExecClient("true", timeout=float("nan") if value == "abc" else float(value))
    assert _snapshot(tmp_path) == before


def test_timeout_with_a_python_adapter_is_refused(capsys):
    code = main(
        ["golden", "check", "--adapter", "refcla.golden.adapters.broken:BrokenAdapter",
         "--timeout", "5", "--units", "beta"]
    )  # fmt: skip
    assert code == 2
    assert "--timeout applies to --exec only" in _one_line(capsys.readouterr().err)


def test_exec_of_a_command_that_does_not_exist(tmp_path, capsys):
    before = _snapshot(tmp_path)
    missing = str(tmp_path / "no-such-driver")
    assert main(["golden", "check", "--exec", missing, "--units", "beta"]) == 1
    err = _one_line(capsys.readouterr().err)
    assert "AdapterError: cannot start" in err and missing in err
    assert _snapshot(tmp_path) == before


# --------------------------------------------------------------------------- --exec drivers

#: Answers beta_schedule correctly from the typed inputs (no NumPy), skips the rest.
_ANSWER = textwrap.dedent(
    """
    import json, os, sys, time

    def f(v):
        return float.fromhex(v["f64"]) if isinstance(v, dict) else float(v)

    def answer(req):
        inp = req["inputs"]
        if req["method"] != "beta_schedule":
            return {"id": req["id"], "skip": "beta only"}
        n = inp["n_batches"]["data"]
        s, i, e = f(inp["start"]), f(inp["increment"]), f(inp["end"])
        return {"id": req["id"], "outputs": {"beta": [min(e, s + i * k) for k in n]}}
    """
)


def _driver(tmp_path: Path, body: str) -> str:
    script = tmp_path / "driver.py"
    script.write_text(
        _ANSWER
        + f"open({str(tmp_path / 'pid')!r}, 'w').write(str(os.getpid()))\n"
        + "n = 0\nfor line in sys.stdin:\n    req = json.loads(line)\n"
        + "    if req['method'] == 'capabilities':\n"
        + "        print(json.dumps({'id': req['id'], 'skip': 'none'}), flush=True)\n"
        + "        continue\n"
        + "    n += 1\n"
        + textwrap.indent(textwrap.dedent(body), "    ")
    )
    return f"{sys.executable} {script}"


def _check_json(cmd: str, *extra: str, capsys) -> tuple[int, dict]:
    code = main(["golden", "check", "--exec", cmd, "--units", "beta,sumtree", "--json", *extra])
    return code, json.loads(capsys.readouterr().out)


def _assert_gone(tmp_path: Path) -> None:
    pid = int((tmp_path / "pid").read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_a_well_behaved_driver_passes(tmp_path, capsys):
    code, out = _check_json(
        _driver(tmp_path, "print(json.dumps(answer(req)), flush=True)"), capsys=capsys
    )
    assert code == 0 and out["units"] == {"beta": "pass", "sumtree": "skip"}, out


def test_a_hung_driver_is_killed_after_the_first_timeout(tmp_path, capsys):
    cmd = _driver(tmp_path, "time.sleep(3600)")
    start = time.monotonic()
    code, out = _check_json(cmd, "--timeout", "0.5", capsys=capsys)
    assert time.monotonic() - start < 20  # one timeout, not one per case
    assert code == 1
    first, *rest = out["cases"]
    assert first["status"] == "error"
    assert "no response in 0.5 s" in first["detail"] and "stopped" in first["detail"]
    assert rest and all(c["status"] == "error" for c in rest)
    assert all("not run: driver timed out at beta.json tcId 1" in c["detail"] for c in rest)
    _assert_gone(tmp_path)


def test_a_late_reply_is_never_matched_to_the_next_case(tmp_path, capsys):
    body = """
    if n == 1:
        time.sleep(2.0)
    print(json.dumps(answer(req)), flush=True)
    """
    code, out = _check_json(_driver(tmp_path, body), "--timeout", "0.5", capsys=capsys)
    assert code == 1
    details = " ".join(c["detail"] for c in out["cases"])
    assert "response id" not in details
    assert "not run: driver timed out at beta.json tcId 1" in details
    _assert_gone(tmp_path)


def test_a_stale_duplicate_reply_is_discarded(tmp_path, capsys):
    body = """
    reply = json.dumps(answer(req))
    print(reply, flush=True)
    if n == 1:
        print(reply, flush=True)  # a duplicate with the old id, before the next reply
    """
    code, out = _check_json(_driver(tmp_path, body), capsys=capsys)
    assert code == 0 and out["units"]["beta"] == "pass", out


def test_a_reply_from_the_future_stops_the_driver(tmp_path, capsys):
    body = """
    reply = answer(req)
    reply["id"] += 5
    print(json.dumps(reply), flush=True)
    """
    code, out = _check_json(_driver(tmp_path, body), capsys=capsys)
    assert code == 1
    first, *rest = out["cases"]
    assert "response id 6, expected 1" in first["detail"]
    assert all("not run:" in c["detail"] for c in rest)


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("sys.exit(3)", "driver exited with code 3"),
        ("os.kill(os.getpid(), 9)", "driver killed by signal 9 (SIGKILL)"),
    ],
)
def test_a_crashed_driver_is_reported_with_its_exit_code_or_signal(body, needle, tmp_path, capsys):
    code, out = _check_json(_driver(tmp_path, body), capsys=capsys)
    assert code == 1
    first, *rest = out["cases"]
    assert needle in first["detail"], first
    assert "None" not in first["detail"]
    assert rest and all(f"not run: {needle} at beta.json tcId 1" in c["detail"] for c in rest)


def test_exec_client_after_a_crash_fails_at_once_with_the_code(tmp_path):
    cmd = _driver(tmp_path, "sys.exit(3)")
    with ExecClient(cmd, timeout=30) as client:
        with pytest.raises(AdapterError, match="exited with code 3"):
            client.call("beta_schedule", {"start": 0.4})
        start = time.monotonic()
        with pytest.raises(AdapterError, match="exited with code 3"):
            client.call("beta_schedule", {"start": 0.4})
        assert time.monotonic() - start < 1


def test_check_adapter_passes_the_timeout(tmp_path):
    cmd = _driver(tmp_path, "time.sleep(3600)")
    start = time.monotonic()
    report = check_adapter(exec_cmd=cmd, units=["beta"], timeout=0.3)
    assert time.monotonic() - start < 15
    assert not report.ok
    assert "no response in 0.3 s" in report.results[0].detail
