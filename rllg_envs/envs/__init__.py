"""The six RLLG tasks, one module each.  Make them through ``gym.make``."""

import os

# Headless machines have no display for GLFW; EGL renders offscreen.  This is only a
# default: an explicit MUJOCO_GL (egl, osmesa, glfw) is respected.  It must be set
# before dm_control is first imported, hence here, above every task module.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

