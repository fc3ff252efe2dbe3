"""The command line is cheap to start and reports its version."""

import subprocess
import sys

from refcla import __version__
from refcla.cli import build_parser, main


def test_version_flag(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert __version__ in capsys.readouterr().out


def test_help_imports_nothing_heavy():
    code = (
        "import sys; from refcla.cli import build_parser; build_parser().format_help();"
        "heavy = [m for m in ('numpy', 'numba', 'mujoco', 'dm_control') if m in sys.modules];"
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_parser_has_subcommands():
    text = build_parser().format_help()
    assert "memory" in text
