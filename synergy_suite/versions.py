"""The machine and the versions a result was made with, for every report to record.

Why: the same seeded command gives other figures under another MuJoCo (a light bulb
policy scored 95 % under MuJoCo 4.2.0 and 91 % under 4.1.0), so a figure without
its versions cannot be checked. constraints.txt pins the versions the committed
reports ran with.
"""

import os
import platform
from importlib.metadata import PackageNotFoundError, version
from typing import Dict

PACKAGES = ("mujoco", "dm-control", "jax", "jaxlib", "numpy")


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def report() -> Dict[str, str]:
    """{"python": ..., "mujoco": ..., ..., "machine": "N cores, CPU"}."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "not installed"
    versions["machine"] = f"{os.cpu_count()} cores, {_cpu()}"
    return versions


def describe() -> str:
    """One line: `2 cores, CPU; Python 3.11.7, MuJoCo 4.2.0, dm_control 1.0.54, JAX 0.10.2`."""
    v = report()
    return (f"{v['machine']}; Python {v['python']}, MuJoCo {v['mujoco']}, dm_control "
            f"{v['dm-control']}, JAX {v['jax']}")
