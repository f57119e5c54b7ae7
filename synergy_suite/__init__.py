"""synergy_suite: natural grasping and relocation with the ADROIT hand.

Sub-packages: `tasks` (dm_control composer tasks), `models` (JAX synergy
models) and `agents` (the NPG agent).
"""

import os

# Headless by default: without a display, dm_control would try GLFW and warn.
# EGL ships with Mesa on these machines; a user's own MUJOCO_GL always wins.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"
