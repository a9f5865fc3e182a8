"""The imocap command reports user errors in one line, without a traceback."""

import subprocess
import sys


def _imocap(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "imocap.cli.main", *args], capture_output=True, text=True, timeout=60)


def test_help_lists_subcommands():
    out = _imocap("--help")
    assert out.returncode == 0
    assert "plot" in out.stdout


def test_missing_recording_is_a_clear_error(tmp_path):
    out = _imocap("plot", "imu", str(tmp_path / "nope.npz"))
    assert out.returncode == 2
    assert "no file at" in out.stderr
    assert "Traceback" not in out.stderr
