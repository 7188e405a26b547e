"""Shared pytest settings for the quad_jax test suite.

JAX settings:

* dtype: the default float32 is kept globally (it is what the library runs
  with); tests that need float64 (gradient checks, tight tolerances) use the
  ``jax.enable_x64(True)`` context manager (``jax.experimental.enable_x64`` no
  longer exists in this JAX version) or explicit dtypes.
* persistent compilation cache in a user cache directory, so repeated test runs
  skip recompiling the bigger jitted functions (vmapped planners, MJX steps).
* ``jax_numpy_rank_promotion`` is left at "allow". kinematics, gaits, swing,
  planner, body and config pass with "raise" (checked by running their tests
  with ``JAX_NUMPY_RANK_PROMOTION=raise``), but other modules still rely on
  implicit rank promotion (e.g. ``quad_jax.opt.estimators.hybrid`` subtracts a
  ``(3,)`` array from a ``(128, 3)`` one), and this file configures the whole
  suite. Switch it on here once the full suite passes with it.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from quad_jax.core.cache import enable_compilation_cache  # noqa: E402

try:
    enable_compilation_cache()
except OSError:  # read-only home: run without the persistent cache
    pass


@pytest.fixture(scope="session")
def shared_dir() -> Path | None:
    """The team's shared folder (``<workspace>/shared``) next to the checkout, or None."""
    path = Path(__file__).resolve().parents[2] / "shared"
    return path if path.is_dir() else None


@pytest.fixture
def load_experiment(monkeypatch):
    """``load_experiment("name")`` imports ``experiments/name.py`` as module ``name``."""

    def load(name: str):
        path = Path(__file__).resolve().parents[1] / "experiments" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        monkeypatch.setitem(sys.modules, name, module)  # dataclasses look the module up
        spec.loader.exec_module(module)
        return module

    return load


# Gains and limits at which the planar robot's explicit PD makes its physics diverge.
DIVERGING_PLANAR = {"pd_gains": {"kp": 1e4, "kd": 1e3}, "torque_limits": [1e4, 1e4]}


@pytest.fixture
def planar_spec(tmp_path):
    """``planar_spec(**changes)``: the built-in planar spec with ``changes`` (a None value
    removes the key), written to ``tmp_path / "weak.yaml"`` with an absolute MJCF path."""
    import yaml

    from quad_jax.robot.loader import builtin_spec_path

    def write(**changes):
        path = builtin_spec_path("planar")
        spec = yaml.safe_load(path.read_text())
        spec["mjcf"] = str((path.parent / spec["mjcf"]).resolve())
        spec.update(changes)
        spec = {k: v for k, v in spec.items() if v is not None}
        out = tmp_path / "weak.yaml"
        out.write_text(yaml.safe_dump(spec))
        return out

    return write
