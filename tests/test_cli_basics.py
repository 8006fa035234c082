"""The command line's contract: instant help, one-line errors with exit status 2, lazy imports."""

import subprocess
import sys

HEAVY = ["casadi", "cvxpy", "matplotlib", "hmmlearn", "bleak", "scipy", "shapely", "filterpy"]


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "hsiopt", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_commands_and_exits_zero():
    result = run_cli("--help")
    assert result.returncode == 0
    assert "COMMAND" in result.stdout


def test_help_does_not_import_heavy_modules():
    code = (
        "import sys; from hsiopt.cli import build_parser; build_parser(); "
        f"print([m for m in {HEAVY!r} if m in sys.modules])"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_unknown_command_is_one_line_exit_2():
    result = run_cli("no-such-command")
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr
