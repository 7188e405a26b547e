"""Result plots: foot trajectories, joint angles, gait diagrams, swing curves, rollout
logs and learning curves.

Plotting only: every function takes plain arrays / dicts (NumPy or JAX) that were
computed elsewhere, writes one image and returns its path. Figures are built with
:class:`matplotlib.figure.Figure` and the Agg canvas directly, so nothing here touches
pyplot's global state or the user's backend: the plots work headless (CI, MJX workers)
and in notebooks alike, and each figure is released after it is saved.

Modules:

* :mod:`~quad_jax.jobs.plots.style`: figure creation and saving, the title header,
  the legs' colours, line styles and labels (``LEG_LABELS``, ``LEG_COLORS``);
* :mod:`~quad_jax.jobs.plots.timeline`: sample times, runs of per-sample flags,
  contact bars;
* :mod:`~quad_jax.jobs.plots.foot_paths`: :func:`plot_foot_trajectories`;
* :mod:`~quad_jax.jobs.plots.planned`: :func:`plot_joint_angles`,
  :func:`plot_gait_diagram`, :func:`plot_swing_curves`;
* :mod:`~quad_jax.jobs.plots.rollout`: :func:`plot_base_trajectory`,
  :func:`plot_joint_tracking`, :func:`plot_foot_heights` (``WARMUP_LABEL``);
* :mod:`~quad_jax.jobs.plots.learning`: :func:`plot_learning_curves`.

The package re-exports the plot functions and constants, and the helpers that the
tests check directly.
"""

from __future__ import annotations

from quad_jax.jobs.plots.foot_paths import _group_legs as _group_legs
from quad_jax.jobs.plots.foot_paths import plot_foot_trajectories
from quad_jax.jobs.plots.learning import _log_axis_ticks as _log_axis_ticks
from quad_jax.jobs.plots.learning import plot_learning_curves
from quad_jax.jobs.plots.planned import plot_gait_diagram, plot_joint_angles, plot_swing_curves
from quad_jax.jobs.plots.rollout import WARMUP_LABEL
from quad_jax.jobs.plots.rollout import _forward_velocity as _forward_velocity
from quad_jax.jobs.plots.rollout import _scored_mask as _scored_mask
from quad_jax.jobs.plots.rollout import _torque_panel as _torque_panel
from quad_jax.jobs.plots.rollout import plot_base_trajectory, plot_foot_heights, plot_joint_tracking
from quad_jax.jobs.plots.style import LEG_COLORS, LEG_LABELS
from quad_jax.jobs.plots.style import _new_figure as _new_figure
from quad_jax.jobs.plots.timeline import _runs as _runs

__all__ = [
    "LEG_COLORS",
    "LEG_LABELS",
    "WARMUP_LABEL",
    "plot_base_trajectory",
    "plot_foot_heights",
    "plot_foot_trajectories",
    "plot_gait_diagram",
    "plot_joint_angles",
    "plot_joint_tracking",
    "plot_learning_curves",
    "plot_swing_curves",
]
