"""MuJoCo MJX, imported without the notice it prints when its optional Warp backend is absent.

quad_jax runs MJX with ``impl="jax"`` only, so the "Failed to import warp" lines that
``import mujoco.mjx`` prints to stdout without Warp are noise. This module sits at the
bottom of the package (it imports nothing from quad_jax), so any module can take ``mjx``
from here without an import cycle::

    from quad_jax.core.mjx_import import mjx
"""

from __future__ import annotations

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx

__all__ = ["mjx"]
