"""The stub (supple/_supple.pyi) says what the module has: mypy's stubtest compares them
(skipped where mypy is not installed)."""

import os
import subprocess
import sys

import pytest


def test_the_stub_matches_the_module():
    pytest.importorskip("mypy")
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "supple._supple"], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Success" in r.stdout
