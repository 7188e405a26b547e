"""Writing results: atomic files, strict JSON, output folders checked before any work.

Every result file is written to a temporary file in the same folder and renamed
over the target (``os.replace`` is atomic on POSIX and Windows), so an
interrupted or failed write (full disk, killed process) leaves the previous
file intact and no temporary file behind. JSON is strict: non-finite numbers
are written as ``null``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path

from quad_jax.core.yaml_io import ConfigError, shorten


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success it replaces ``path``.

    On any exception the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix,
                               dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return Path(path)


def atomic_write_text(path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def finite_or_none(obj):
    """A copy of a JSON-like tree with NaN / inf floats replaced by None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    return obj


def strict_json(obj, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj`` (non-finite numbers as ``null``), newline-terminated."""
    return json.dumps(finite_or_none(obj), indent=indent, allow_nan=False) + "\n"


def write_json(path, obj, indent: int | None = 2) -> Path:
    """Write ``obj`` as strict JSON, atomically."""
    return atomic_write_text(path, strict_json(obj, indent))


def prepare_output_dir(out_dir, option: str = "--out") -> Path:
    """Create ``out_dir`` if needed and check that files can be written into it.

    Raises:
      ConfigError: an empty path, a path that is a file, or a folder that cannot be
        created or written (read-only, no space), named with the option.
    """
    if out_dir is None or str(out_dir).strip() == "":
        raise ConfigError(f"{option} must name a folder, got an empty path")
    path = Path(out_dir)
    shown = shorten(repr(str(path)), 200)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{option} {shown} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-check-"):
            pass
    except OSError as err:
        raise ConfigError(f"{option} {shown} is not a writable folder: "
                          f"{err.strerror or err}") from None
    return path
