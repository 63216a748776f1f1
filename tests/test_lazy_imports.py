"""A simulated run never imports hardware libraries (serial, sounddevice) or telemetry (rerun)."""

from __future__ import annotations

from tests.support import run_python

CHECK = """
import sys
from robot_runtime.cli import main
code = main(["run", "--duration", "5"])
loaded = [m for m in ("serial", "sounddevice", "rerun") if m in sys.modules]
print("LOADED", loaded)
sys.exit(code)
"""


def test_simulated_run_loads_no_hardware_library():
    result = run_python(CHECK)
    assert result.returncode == 0, result.stderr
    assert "LOADED []" in result.stdout
