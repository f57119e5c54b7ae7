"""synergy_suite: natural grasping and relocation with the ADROIT hand.

Sub-packages: `tasks` (dm_control composer tasks), `models` (JAX synergy
models) and `agents` (the NPG agent).
"""

import logging
import os

# JAX probes for a TPU at its first use and logs a warning when there is none; on
# the CPU or GPU machines this toolkit runs on, that line is noise.
logging.getLogger("jax._src.xla_bridge").addFilter(
    lambda record: "Unable to initialize backend 'tpu'" not in record.getMessage())

# Headless by default: without a display, dm_control would try GLFW and warn.
# EGL ships with Mesa on these machines; a user's own MUJOCO_GL always wins.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
