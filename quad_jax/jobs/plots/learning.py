"""Learning curves of an optimisation run (the per-iteration rows of
``history.json``): objective, speed and cost of transport per iteration, the
objective on a log axis with readable ticks, and a top axis of cumulative rollouts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, MaxNLocator, NullFormatter

from quad_jax.jobs.plots.style import _header, _header_height, _new_figure, _save


def _log_axis_ticks(ax, values: np.ndarray) -> None:
    """Log y axis with plain-number tick labels at a density that suits the range.

    Up to about a decade (e.g. 1.1 .. 6): the "nice" values 1, 1.2, 1.5, 2, 2.5, 3, 4,
    5, 6, 8 (times powers of ten) inside the range, thinned to at most 9; one to
    three decades: 1, 2, 5 per decade; more: powers of ten. Minor ticks carry no
    labels. Data with values <= 0 keep a linear axis (a log axis cannot show them).
    """
    finite = values[np.isfinite(values)]
    if finite.size == 0 or np.any(finite <= 0):
        return
    ax.set_yscale("log")
    lo, hi = float(finite.min()), float(finite.max())
    decades = float(np.log10(hi / lo))
    if decades < 1.2:
        exponents = range(int(np.floor(np.log10(lo))) - 1, int(np.ceil(np.log10(hi))) + 1)
        nice = [m * 10.0**k for k in exponents for m in (1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8)]
        ticks = [v for v in nice if lo / 1.05 <= v <= hi * 1.05]
        while len(ticks) > 9:
            ticks = ticks[::2]
        major = FixedLocator(ticks)
    elif decades < 3.0:
        major = LogLocator(base=10.0, subs=(1.0, 2.0, 5.0))
    else:
        major = LogLocator(base=10.0, numticks=8)
    ax.yaxis.set_major_locator(major)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _pos: f"{y:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _interp_linear_ends(x, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp`` that continues the first / last segment's slope beyond the ends
    (clamping would pile the ticks of a secondary axis up at the edges)."""
    x = np.asarray(x, dtype=float)
    y = np.interp(x, xp, fp)
    if xp.shape[0] >= 2:
        lo = (fp[1] - fp[0]) / (xp[1] - xp[0])
        hi = (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])
    else:
        lo = hi = fp[0] / xp[0] if xp[0] else 1.0
    y = np.where(x < xp[0], fp[0] + (x - xp[0]) * lo, y)
    return np.where(x > xp[-1], fp[-1] + (x - xp[-1]) * hi, y)


def _rollouts_axis(ax, it: np.ndarray, rollouts: np.ndarray) -> None:
    """Secondary top x axis: cumulative rollouts at each iteration (interpolated).

    Left out unless both series increase strictly (the mapping must be invertible).
    """
    if np.any(np.diff(it) <= 0) or np.any(np.diff(rollouts) <= 0):
        return
    secondary = ax.secondary_xaxis(
        "top", functions=(lambda i: _interp_linear_ends(i, it, rollouts),
                          lambda r: _interp_linear_ends(r, rollouts, it)))
    secondary.set_xlabel("rollouts", fontsize=8)
    secondary.tick_params(labelsize=7)
    secondary.xaxis.set_major_locator(MaxNLocator(nbins=6, integer=True))


def plot_learning_curves(history, path, target_speed=None,
                         title="Optimisation progress", subtitle: str | None = None) -> Path:
    """Objective, speed and cost of transport per iteration of an optimisation run.

    Three panels: the objective (best so far, population min and median; log
    axis, see :func:`_log_axis_ticks`), then the mean forward velocity and the
    cost of transport of each iteration's best candidate (the population member
    with the lowest objective in that iteration, as recorded by
    ``GaitOptimizer.step``), with the commanded speed and a +-5 % band. Each panel
    has the cumulative rollouts on a top axis when the history records them.

    Args:
      history: list of per-iteration dicts (``history.json``) with ``iteration``,
        ``best_value``, ``pop_min``, ``pop_median``, ``speed``, ``cot`` and
        (optional) ``rollouts``.
      path: output image file.
      target_speed: commanded speed, drawn as a reference line with a +-5 % band.
      title: figure title.
      subtitle: optional line under the title (e.g. the run's robot and optimiser).

    Returns:
      The saved path.
    """
    if not history:
        raise ValueError("history is empty: nothing to plot")
    col = lambda key: np.array([h[key] for h in history], dtype=float)  # noqa: E731
    it = col("iteration")
    marker = dict(marker="o", markersize=3) if len(it) <= 30 else {}
    fig = _new_figure((13.5, 4.4 + _header_height(title, subtitle)))
    top = _header(fig, title, subtitle)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    ax1.plot(it, col("best_value"), label="best so far", color="k", **marker)
    ax1.plot(it, col("pop_min"), label="population min", alpha=0.7, **marker)
    ax1.plot(it, col("pop_median"), label="population median", alpha=0.7, **marker)
    _log_axis_ticks(ax1, np.concatenate([col("best_value"), col("pop_min"), col("pop_median")]))
    ax1.set_ylabel("objective (lower is better)")
    ax1.set_title("objective", fontsize=10)
    ax2.plot(it, col("speed"), color="tab:blue", label="iteration's best candidate", **marker)
    if target_speed is not None:
        ax2.axhline(target_speed, color="tab:red", linestyle="--",
                    label=f"commanded {target_speed:g} m/s")
        ax2.axhspan(0.95 * target_speed, 1.05 * target_speed, color="tab:red", alpha=0.1,
                    label="commanded \u00b15 %")
    ax2.set_ylabel("mean forward velocity / m/s")
    ax2.set_title("speed of each iteration's best candidate", fontsize=10)
    ax3.plot(it, col("cot"), color="tab:green", label="iteration's best candidate", **marker)
    ax3.set_ylabel("cost of transport")
    ax3.set_title("cost of transport of each iteration's best candidate", fontsize=10)
    has_rollouts = all("rollouts" in h for h in history)
    for ax in (ax1, ax2, ax3):
        ax.set_xlabel("iteration")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, linestyle="--", alpha=0.5)
        ax.legend(fontsize=8, framealpha=0.9)
        if has_rollouts:
            _rollouts_axis(ax, it, col("rollouts"))
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top), w_pad=2.0)
    return _save(fig, path)
