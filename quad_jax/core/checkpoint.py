"""Data-only checkpoints: arrays in an ``.npz`` (no pickle), everything else as JSON.

A checkpoint holds the run's config, the flattened leaves of its state pytree and
its history. Loading never executes anything from the file: ``np.load`` runs with
``allow_pickle=False`` and the JSON part is parsed as data. Before any array is
used, the file is checked against the run that resumes it: the same config, and
every leaf with the shape and dtype of the freshly initialised state.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import jax
import numpy as np

from quad_jax.core.files import atomic_write_bytes
from quad_jax.core.yaml_io import ConfigError, shorten

CHECKPOINT_NAME = "checkpoint.npz"
FORMAT = "quad_jax.checkpoint/2"  # 2: phase offsets in theta are 4 search units per cycle
MAX_CHECKPOINT_BYTES = 1 << 30


class CheckpointError(ConfigError):
    """A checkpoint file is missing, corrupt, or belongs to another run."""


def save(path, config: dict, state, history: list) -> Path:
    """Write ``state`` (any pytree of arrays and numbers), its config and history."""
    leaves = [np.asarray(x) for x in jax.tree.leaves(jax.device_get(state))]
    meta = {"format": FORMAT, "config": config, "history": history, "num_leaves": len(leaves)}
    arrays = {f"leaf_{i:04d}": x for i, x in enumerate(leaves)}
    # allow_nan: the history may hold NaN statistics; they must resume exactly.
    arrays["meta"] = np.frombuffer(json.dumps(meta, allow_nan=True).encode("utf-8"), np.uint8)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())


def _read(path: Path) -> tuple[dict, list]:
    shown = shorten(repr(str(path)), 200)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {shown} does not exist or is not a file")
    if path.stat().st_size > MAX_CHECKPOINT_BYTES:
        raise CheckpointError(f"checkpoint {shown} is larger than {MAX_CHECKPOINT_BYTES} bytes")
    try:
        with np.load(path, allow_pickle=False) as npz:
            files = {name: npz[name] for name in npz.files}
        meta = json.loads(files.pop("meta").tobytes().decode("utf-8"))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError):
        raise CheckpointError(f"checkpoint {shown} is not a readable quad_jax checkpoint "
                              "(truncated, corrupt or another format)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {shown} has an unknown format; expected {FORMAT}")
    count = meta.get("num_leaves")
    names = [f"leaf_{i:04d}" for i in range(count if isinstance(count, int) else -1)]
    if sorted(files) != names or not isinstance(meta.get("history"), list):
        raise CheckpointError(f"checkpoint {shown} is incomplete (arrays or history missing)")
    return meta, [files[n] for n in names]


def load(path, config: dict, template):
    """Restore ``(state, history)`` saved by :func:`save` for a run with ``config``.

    Args:
      path: the ``.npz`` file.
      config: the resuming run's config (``model_dump()``); it must equal the saved one.
      template: a state of the resuming run (e.g. freshly initialised); the saved
        leaves must match its leaves' shapes and dtypes, and take its tree structure.

    Raises:
      CheckpointError: naming the file and what does not match.
    """
    path = Path(path)
    shown = shorten(repr(str(path)), 200)
    meta, leaves = _read(path)
    diffs = dict_diff(meta.get("config"), config)
    if diffs:
        raise CheckpointError(f"cannot resume from {shown}: its config differs in "
                              f"{', '.join(diffs[:8])}; resume with the same config or start "
                              "afresh in another folder")
    expected, treedef = jax.tree.flatten(template)
    if len(expected) != len(leaves):
        raise CheckpointError(f"checkpoint {shown} holds {len(leaves)} arrays, this run's state "
                              f"{len(expected)}")
    for i, (saved, want) in enumerate(zip(leaves, expected)):
        want = np.asarray(want)
        if saved.shape != want.shape or saved.dtype != want.dtype:
            raise CheckpointError(
                f"checkpoint {shown}: array {i} is {saved.dtype}{list(saved.shape)}, this run "
                f"expects {want.dtype}{list(want.shape)}")
    return jax.tree.unflatten(treedef, leaves), list(meta["history"])


def dict_diff(a, b, prefix: str = "") -> list:
    """Dotted keys where two nested dicts differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            out += dict_diff(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".") or "(whole config)"]
