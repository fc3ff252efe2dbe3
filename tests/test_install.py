"""Installs as users make them: where Numba's cache goes, and the README's set-up commands.

The cache tests run a copy of the package (no ``__pycache__``) in a subprocess, so that a
kernel really compiles and the files it leaves behind can be found. The test marked
``install`` builds a fresh venv and runs the README's two set-up commands in order; it
takes minutes and needs the network or pip's cache, so it runs only with
``REFCLA_INSTALL_TEST=1`` (``.ci/run`` sets it).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "refcla"

# Compile one cached kernel and report where Numba put it.
COMPILE = """
import json, sys
{pre}
import refcla
import refcla.replay.sumtree as t
assert t.tree_depth(1024) == 10
import numba
print(json.dumps({{
    "file": refcla.__file__,
    "cache_dir": numba.config.CACHE_DIR,
    "hits": sum(t.tree_depth.stats.cache_hits.values()),
    "misses": sum(t.tree_depth.stats.cache_misses.values()),
}}))
"""


def _package_copy(tmp_path: Path) -> Path:
    site = tmp_path / "site"
    shutil.copytree(PACKAGE, site / "refcla", ignore=shutil.ignore_patterns("__pycache__"))
    return site


def _compile(site: Path, env_extra: dict, pre: str = "") -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.pop("NUMBA_DISABLE_JIT", None)
    env.update(PYTHONPATH=str(site), **env_extra)
    out = subprocess.run(
        [sys.executable, "-c", COMPILE.format(pre=pre)],
        capture_output=True,
        text=True,
        cwd=site.parent,
        env=env,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cache_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc"))


@pytest.mark.parametrize("numba_first", [False, True], ids=["refcla-first", "numba-first"])
def test_numba_cache_goes_to_the_user_cache_not_the_package(tmp_path, numba_first):
    """A cache left in site-packages/refcla must not shadow a later editable install."""
    site = _package_copy(tmp_path)
    xdg = tmp_path / "xdg"
    pre = "import numba" if numba_first else ""
    first = _compile(site, {"XDG_CACHE_HOME": str(xdg)}, pre)
    assert Path(first["file"]).parent == site / "refcla"
    assert _cache_files(site) == []
    assert first["cache_dir"] == str(xdg / "refcla" / "numba")
    assert first["misses"] == 1
    assert any(p.name.startswith("sumtree.tree_depth") for p in _cache_files(xdg))
    # A second process finds the compiled kernel there.
    second = _compile(site, {"XDG_CACHE_HOME": str(xdg)}, pre)
    assert (second["hits"], second["misses"]) == (1, 0)
    assert _cache_files(site) == []


def test_a_users_numba_cache_dir_is_kept(tmp_path):
    site = _package_copy(tmp_path)
    mine = tmp_path / "mine"
    got = _compile(site, {"NUMBA_CACHE_DIR": str(mine), "XDG_CACHE_HOME": str(tmp_path / "x")})
    assert got["cache_dir"] == str(mine)
    assert _cache_files(mine) and _cache_files(site) == []
    assert not (tmp_path / "x").exists()


def test_unwritable_cache_home_falls_back_to_a_private_temp_dir(tmp_path):
    """An XDG_CACHE_HOME that cannot be created (under a regular file, even for root)."""
    site = _package_copy(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    got = _compile(site, {"XDG_CACHE_HOME": str(blocker / "cache"), "TMPDIR": str(tmp)})
    cache = Path(got["cache_dir"])
    assert cache.parent == tmp and cache.name.startswith("refcla-numba-")
    assert cache.stat().st_mode & 0o077 == 0  # private: cache files are loaded as code
    assert _cache_files(cache) and _cache_files(site) == []


def test_a_temp_dir_owned_by_someone_else_is_not_used(tmp_path, monkeypatch):
    from refcla import _numba_cache

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file" / "cache"))
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    planted = tmp_path / f"refcla-numba-{os.getuid()}"
    planted.mkdir(mode=0o777)
    os.chmod(planted, 0o777)  # writable by anyone: someone could plant cache files
    path = Path(_numba_cache.default_cache_dir())
    assert path != planted and path.parent == tmp_path
    assert path.stat().st_mode & 0o077 == 0


def test_the_cache_set_up_imports_nothing_heavy():
    code = (
        "import sys, os; os.environ.pop('NUMBA_CACHE_DIR', None); import refcla.cli;"
        "print(','.join(m for m in ('numpy', 'numba') if m in sys.modules));"
        "print(os.environ['NUMBA_CACHE_DIR'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    heavy, cache = out.stdout.splitlines()
    assert heavy == "" and cache.endswith(os.path.join("refcla", "numba"))


# --------------------------------------------------------------------------- fresh venv


def _tracked_tree(dest: Path) -> Path:
    """The working-tree files git tracks (uncommitted edits included), copied to ``dest``."""
    names = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.split(b"\0")
    for raw in names:
        if not raw:
            continue
        name = raw.decode()
        src = ROOT / name
        if src.is_file():  # a tracked file deleted in the working tree is left out
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    return dest


def _untracked_package_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "--others", "--exclude-standard", "refcla"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    return [n for n in out.stdout.splitlines() if n.endswith(".py")]


@pytest.mark.install
@pytest.mark.skipif(
    os.environ.get("REFCLA_INSTALL_TEST") != "1", reason="set REFCLA_INSTALL_TEST=1 (slow)"
)
def test_readme_setup_commands_compose_in_one_fresh_venv(tmp_path):
    """README: ``pip install . && refcla train``, then ``pip install -e ".[test]"``.

    For time, ``refcla train`` runs 300 steps into a temporary ``--out`` (the README
    runs the default length); every kernel still compiles once, as after a real
    install. The README's ``pytest`` is not run here: CI runs it separately. Afterwards,
    from a directory other than the checkout, ``refcla --version`` works and ``import
    refcla`` is the checkout's.
    """
    if not shutil.which("git") or not (ROOT / ".git").exists():
        pytest.skip("needs the git checkout")
    checkout = _tracked_tree(tmp_path / "checkout")
    for name in _untracked_package_files():  # new modules not yet added to git
        shutil.copy2(ROOT / name, checkout / name)
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    bindir = env_dir / "bin"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "PYTHON"))}
    env.pop("VIRTUAL_ENV", None)
    env.update(
        PATH=f"{bindir}{os.pathsep}{env.get('PATH', '')}",
        VIRTUAL_ENV=str(env_dir),
        XDG_CACHE_HOME=str(tmp_path / "user-cache"),  # a fresh user: no compiled kernels
        PIP_DISABLE_PIP_VERSION_CHECK="1",
    )
    if "PIP_CACHE_DIR" not in env:  # reuse pip's cache of the real user
        env["PIP_CACHE_DIR"] = str(Path.home() / ".cache" / "pip")

    def sh(command: str, cwd: Path) -> subprocess.CompletedProcess:
        done = subprocess.run(
            ["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True, timeout=900
        )
        assert done.returncode == 0, f"{command}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        return done

    run_dir = tmp_path / "run"
    sh(
        f"pip install -q . && refcla train --steps 300 --no-progress --out {run_dir}",
        checkout,
    )
    assert (run_dir / "summary.json").exists()
    site = Path(
        sh(
            "python -c 'import sysconfig; print(sysconfig.get_paths()[\"purelib\"])'", tmp_path
        ).stdout.strip()
    )
    installed = site / "refcla"
    assert installed.is_dir() and _cache_files(installed) == []
    sh('pip install -q -e ".[test]"', checkout)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    version = sh("refcla --version", elsewhere).stdout
    assert version.split()[-1] == _version_of(checkout)
    where = sh('python -c "import refcla; print(refcla.__file__)"', elsewhere).stdout.strip()
    assert Path(where).resolve() == (checkout / "refcla" / "__init__.py").resolve()
    assert not installed.exists()  # nothing left to shadow the editable install


def _version_of(checkout: Path) -> str:
    for line in (checkout / "refcla" / "__init__.py").read_text().splitlines():
        if line.startswith("__version__"):
            return line.split("=", 1)[1].strip().strip("\"'")
    raise AssertionError("no __version__")
