"""Test helper: run a script in a fresh Python with forced host CPU devices."""

from __future__ import annotations

import os
import subprocess
import sys


def run_with_host_devices(script: str, num_devices: int, timeout: int = 600):
    """Runs ``script`` in a fresh Python with ``num_devices`` forced host CPU devices (device
    count is fixed when JAX starts, hence the subprocess). Returns the CompletedProcess."""
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={num_devices}",
               JAX_PLATFORMS="cpu")
    return subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=timeout)
