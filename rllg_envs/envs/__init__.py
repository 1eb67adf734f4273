"""The six RLLG tasks, one module each.  Make them through ``gym.make``."""

import os
import sys

# Headless machines have no display for GLFW; EGL renders offscreen.  This is only a
# default: an explicit MUJOCO_GL (egl, osmesa, glfw) is respected.  It must be set
# before dm_control is first imported, hence here, above every task module.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"


def _load_triton_before_mesa() -> None:
    """PyPI's CUDA build of torch (the only torch pip finds for Python 3.10 and 3.12 without
    PyTorch's own index) ships triton.  Triton's bundled LLVM crashes the process (SIGSEGV)
    when it loads after Mesa's LLVM, which dm_control loads on import for EGL/OSMesa
    rendering; torch loads triton lazily, when a script makes its first optimizer or
    compiles, typically after making an env.  Loaded first, the two coexist.  Nothing is
    done where triton is not installed (torch's CPU builds have none)."""
    import importlib.util

    if "triton" not in sys.modules and importlib.util.find_spec("triton") is not None:
        try:
            import triton  # noqa: F401
        except Exception:  # noqa: BLE001 - a broken triton install must not break the envs
            pass


_load_triton_before_mesa()
