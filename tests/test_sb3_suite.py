"""Stable-Baselines3's own tests, run on DCPU by ``.ci/sb3_suite.py`` (which downloads them with pip)."""

import subprocess
import sys
from pathlib import Path

import pytest


@pytest.mark.slow
def test_the_sb3_test_suite_passes_on_dcpu():
    script = Path(__file__).parents[1] / ".ci" / "sb3_suite.py"
    result = subprocess.run(
        [sys.executable, str(script), "-q", "-p", "no:warnings", "-rfs"], capture_output=True, text=True, timeout=900
    )
    assert result.returncode == 0, result.stdout[-8000:] + result.stderr[-2000:]
    assert " passed" in result.stdout.splitlines()[-1] and "failed" not in result.stdout.splitlines()[-1]
