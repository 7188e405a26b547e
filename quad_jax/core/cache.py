"""JAX's persistent compilation cache, kept in the user's cache directory.

MJX rollouts take tens of seconds to compile on a CPU; with the cache a second
run of the same program loads them in a few seconds. The directory is
``$QUAD_JAX_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/quad_jax/jax`` (default
``~/.cache/quad_jax/jax``); set ``QUAD_JAX_CACHE_DIR=off`` to disable it.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path


def cache_dir() -> Path | None:
    """The cache directory, or None when disabled."""
    env = os.environ.get("QUAD_JAX_CACHE_DIR")
    if env is not None:
        return None if env.lower() in ("", "0", "off", "none") else Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "quad_jax" / "jax"


def enable_compilation_cache(min_compile_seconds: float = 1.0) -> Path | None:
    """Turn the persistent cache on for compilations slower than ``min_compile_seconds``.

    Returns the cache folder, or None when the cache is disabled or its folder cannot
    be created or written (a warning says so; the run goes on without the cache).
    """
    import jax

    path = cache_dir()
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
        if not os.access(path, os.W_OK):
            raise PermissionError(f"{path} is not writable")
    except OSError as err:
        warnings.warn(f"compilation cache off: {err} (set QUAD_JAX_CACHE_DIR to a writable "
                      "folder, or to 'off')", RuntimeWarning, stacklevel=2)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", min_compile_seconds)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
