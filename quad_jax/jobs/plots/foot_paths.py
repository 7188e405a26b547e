"""Foot trajectories in the hip frames: :func:`plot_foot_trajectories` and its
helpers, which group the legs whose curves coincide (trot: FR = RL, FL = RR) and
draw each group once, with direction arrows and the feet's end points.

Frames follow the tutorial: hip frame with x forward and z DOWN, so the plots of
foot positions invert their vertical axis (deeper = lower on the page).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.legend_handler import HandlerTuple

from quad_jax.gait.gaits import LEG_NAMES
from quad_jax.jobs.plots.style import (
    LEG_COLORS,
    LEG_LABELS,
    _header,
    _header_height,
    _labels_for,
    _new_figure,
    _save,
)
from quad_jax.jobs.plots.timeline import _as_time

_DASH = 3.0  # dash length of shared curves, in line widths
_MAX_PATH_POINTS = 800  # samples per leg used to compare paths (strided above that)


def _short_names(labels: Sequence[str]) -> list:
    """``FR, FL, RR, RL`` for the default labels, else the labels themselves."""
    return list(LEG_NAMES) if tuple(labels) == LEG_LABELS else list(labels)


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance ``(N,)`` of each point ``(N, 2)`` to the polyline through ``line`` ``(M, 2)``."""
    if line.shape[0] == 1:
        return np.linalg.norm(points - line[0], axis=-1)
    a, ab = line[:-1], np.diff(line, axis=0)
    rel = points[:, None, :] - a[None]
    s = np.clip(np.sum(rel * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0.0, 1.0)
    return np.min(np.linalg.norm(rel - s[..., None] * ab, axis=-1), axis=1)


def _group_legs(feet: np.ndarray, tol: float, same_path: bool) -> list:
    """Lists of the legs whose curves coincide within ``tol`` (m), in leg order.

    ``same_path=False`` compares the time series sample by sample (max abs
    difference of x and z). ``same_path=True`` compares the x-z paths as curves,
    whatever the phase: every sample of either leg lies within ``tol`` of the other
    leg's polyline (symmetric Hausdorff distance; long series are strided to
    ``_MAX_PATH_POINTS`` samples). A leg joins the first group whose first leg
    matches it.
    """
    stride = max(1, int(np.ceil(feet.shape[0] / _MAX_PATH_POINTS)))
    groups: list = []
    for i in range(feet.shape[1]):
        for group in groups:
            a, b = feet[:, i], feet[:, group[0]]
            if same_path:
                a, b = a[::stride], b[::stride]
                dist = max(np.max(_distance_to_polyline(a, b)), np.max(_distance_to_polyline(b, a)))
            else:
                dist = np.max(np.abs(a - b))
            if dist <= tol:  # False for NaN: such legs get their own group
                group.append(i)
                break
        else:
            groups.append([i])
    return groups


def _plot_shared(ax, x, y, legs: Sequence[int], linewidth: float) -> tuple:
    """One curve for all ``legs``: dashes that cycle through the legs' colours.

    A single leg gets a solid line. Returns the lines as a tuple: a legend handle
    for ``HandlerTuple`` (which draws them on top of each other, like the curve).
    """
    n = len(legs)
    lines = []
    for k, leg in enumerate(legs):
        style = "-" if n == 1 else (k * _DASH, (_DASH, (n - 1) * _DASH))
        (line,) = ax.plot(x, y, color=LEG_COLORS[leg % len(LEG_COLORS)], linewidth=linewidth,
                          linestyle=style, solid_capstyle="butt", dash_capstyle="butt")
        lines.append(line)
    return tuple(lines)


def _direction_arrows(ax, xs: np.ndarray, zs: np.ndarray, span: float, color) -> None:
    """Arrow heads along a path, pointing the way the foot moves.

    Candidates at every sixth of the arc length (a path sampled over several
    periods repeats itself); those within 10 % of ``span`` of an earlier arrow are
    skipped.
    """
    pts = np.stack([xs, zs], -1)
    pts = pts[np.all(np.isfinite(pts), -1)]
    if pts.shape[0] < 3:
        return
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=-1))])
    placed: list = []
    for frac in np.arange(1, 12, 2) / 12.0:
        k = int(np.searchsorted(arc, frac * arc[-1]))
        ahead = np.flatnonzero(np.linalg.norm(pts[k:] - pts[k], axis=-1) >= 0.03 * span)
        if k >= pts.shape[0] - 1 or ahead.size == 0:
            continue
        if any(np.linalg.norm(pts[k] - p) < 0.1 * span for p in placed):
            continue
        placed.append(pts[k])
        ax.annotate("", xy=tuple(pts[k + ahead[0]]), xytext=tuple(pts[k]), zorder=4,
                    arrowprops=dict(arrowstyle="-|>", color=color, lw=1.0, mutation_scale=14,
                                    shrinkA=0, shrinkB=0))


def _end_rows(end_x: np.ndarray) -> list:
    """Text row of each leg's end label, so that labels of legs ending close together
    along x (trot: FR = RL, FL = RR) are stacked instead of printed on each other."""
    x_mid = float(np.mean(end_x))
    x_span = max(float(np.ptp(end_x)), 1e-9)
    rows: list = []
    for i in range(end_x.shape[0]):
        taken = {r for j, r in enumerate(rows)
                 if abs(end_x[i] - end_x[j]) < 0.6 * x_span
                 and (end_x[i] <= x_mid) == (end_x[j] <= x_mid)}
        rows.append(min(set(range(end_x.shape[0] + 1)) - taken))
    return rows


def _end_points(ax, feet: np.ndarray, names: list, end_q, joint_names) -> list:
    """Dot at each leg's last sample (legs at one spot: nested dots), and its joint
    angles (``FR: q1=.. q2=..``) next to it when ``end_q`` is given.

    Returns the dots, one legend handle per leg.
    """
    end = feet[-1]
    rows = _end_rows(end[:, 0])
    x_mid = float(np.mean(end[:, 0]))
    dots = []
    for i in range(end.shape[0]):
        color = LEG_COLORS[i % len(LEG_COLORS)]
        same_spot = sum(1 for j in range(i) if np.allclose(end[j], end[i], atol=1e-9))
        (dot,) = ax.plot(end[i, 0], end[i, 1], "o", color=color, markersize=9 - 2.5 * same_spot,
                         markeredgecolor="white", markeredgewidth=0.8, zorder=5 + same_spot,
                         linestyle="none")
        dots.append(dot)
        if end_q is None:
            continue
        text = "  ".join(f"{n}={v:.2f}" for n, v in zip(joint_names, end_q[i]))
        left = end[i, 0] <= x_mid
        ax.annotate(f"{names[i]}: {text}", tuple(end[i]),
                    xytext=(4 if left else -4, -24 - 14 * rows[i]),
                    textcoords="offset points", fontsize=8, color=color,
                    va="center", ha="left" if left else "right",
                    bbox=dict(boxstyle="round,pad=0.15", facecolor="white", alpha=0.8,
                              edgecolor="none"), zorder=9)
    return dots


_SHARED_PATH_STYLES = ("-", "--", "-.", ":")


def _foot_path_panel(ax, t, feet, names, tol, end_q, joint_names) -> None:
    """Left panel: one x-z path per group of legs whose paths coincide.

    A path of one leg is drawn in the leg's colour; a path shared by several legs
    in dark grey (solid, then dashed, ... for further shared paths), since the
    legs pass along it at different times. Each leg's dot at the last sample has
    its own legend entry.
    """
    span = max(float(np.nanmax(np.ptp(feet[..., 0], axis=0))),
               float(np.nanmax(np.ptp(feet[..., 1], axis=0))), 1e-9)
    handles, labels = [], []
    shared = 0
    for group in _group_legs(feet, tol, same_path=True):
        xs, zs = feet[:, group[0], 0], feet[:, group[0], 1]
        if len(group) == 1:
            color, style, label = LEG_COLORS[group[0] % len(LEG_COLORS)], "-", \
                f"{names[group[0]]} foot path"
        else:
            color, style = "0.25", _SHARED_PATH_STYLES[shared % len(_SHARED_PATH_STYLES)]
            label = f"{', '.join(names[i] for i in group)}: same path"
            shared += 1
        (line,) = ax.plot(xs, zs, color=color, linestyle=style, linewidth=2.4)
        handles.append(line)
        labels.append(label)
        _direction_arrows(ax, xs, zs, span, color)
    handles += _end_points(ax, feet, names, end_q, joint_names)
    labels += [f"{name} at t = {t[-1]:.2f} s" for name in names]
    ax.set_xlabel("x / m (forward)")
    ax.set_ylabel("z / m (down)")
    ax.set_title("paths in the hip frame (arrows: direction of motion)", fontsize=10)
    ax.invert_yaxis()  # z is positive downwards: deeper points lower on the page
    ax.grid(True, linestyle="--", alpha=0.6)
    ax.margins(x=0.35, y=0.3)
    ax.legend(handles, labels, loc="best", fontsize=8, framealpha=0.9, handlelength=3)


def _foot_time_panels(ax_x, ax_z, t, feet, names, tol) -> None:
    """Right panels: x and z against time, one line per group of legs that move in step."""
    handles, labels = [], []
    for group in _group_legs(feet, tol, same_path=False):
        handles.append(_plot_shared(ax_x, t, feet[:, group[0], 0], group, linewidth=2.0))
        _plot_shared(ax_z, t, feet[:, group[0], 1], group, linewidth=2.0)
        labels.append(" = ".join(names[i] for i in group))
    ax_x.set_ylabel("x / m (forward)")
    ax_z.set_ylabel("z / m (down)")
    ax_z.invert_yaxis()
    ax_z.set_xlabel("time / s")
    for ax in (ax_x, ax_z):
        ax.grid(True, linestyle="--", alpha=0.6)
    ax_x.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=len(labels),
                fontsize=8, frameon=False, handlelength=4, title_fontsize=9,
                title="against time (legs on one line move in step)",
                handler_map={tuple: HandlerTuple(ndivide=1)})


def plot_foot_trajectories(t, feet, path, labels=LEG_LABELS,
                           title="Trot foot trajectories relative to each hip (z down)",
                           joint_angles=None, joint_names=None, subtitle=None) -> Path:
    """Foot paths of the legs in their hip frames, and x, z of each foot against time.

    In a trot all four feet follow the same x-z path, half a period apart (FR with
    RL, FL with RR), so four curves on one path would hide each other. The figure
    therefore has two parts:

    * left, the tutorial's plot: the x-z path in the hip frame, drawn ONCE for
      each group of legs whose paths coincide (within 1 % of the paths' extent,
      whatever the phase) and labelled ``FR, FL, RR, RL: same path`` (dark grey;
      a path of a single leg is drawn in its colour); arrow heads give the
      direction of motion, and a dot in each leg's colour (nested where feet are
      at the same spot) shows where that foot is at the last sample, i.e. how
      far apart in phase the legs on the path are;
    * right, x and z against time, one line per group of legs that move in step,
      labelled ``FR = RL`` and dashed in those legs' colours in turn: the phase
      shift between the groups is the horizontal offset of their lines.

    Args:
      t: sample times, shape ``(T,)``, s.
      feet: foot positions ``(T, L, 2)`` as ``(x, z)``: x forward, z down, m.
      path: output image file.
      labels: one label per leg (default FR, FL, RR, RL, written in short form).
      title: figure title.
      joint_angles: optional joint angles, ``(T, L, J)`` or ``(L, J)``; the
        last sample of each leg is written next to its end point
        (``q1=.. q2=..``, rad).
      joint_names: symbols used in that annotation (default ``q1, q2`` /
        ``q0, q1, q2``).
      subtitle: optional line under the title.

    Returns:
      The saved path.
    """
    feet = np.asarray(feet, dtype=float)
    if feet.ndim != 3 or feet.shape[-1] != 2:
        raise ValueError(f"feet must have shape (T, legs, 2) as (x, z), got {feet.shape}")
    num_t, num_legs, _ = feet.shape
    t = _as_time(t, num_t)
    names = _short_names(_labels_for(labels, num_legs, LEG_LABELS))
    end_q = None
    if joint_angles is not None:
        q = np.asarray(joint_angles, dtype=float)
        end_q = q[-1] if q.ndim == 3 else q
        if end_q.shape[0] != num_legs:
            raise ValueError(f"joint_angles has {end_q.shape[0]} legs, feet has {num_legs}")
        if joint_names is None:
            joint_names = ["q1", "q2"] if end_q.shape[1] == 2 else [f"q{j}" for j in range(end_q.shape[1])]
    finite = feet[np.all(np.isfinite(feet), axis=-1)]
    extent = float(np.max(np.ptp(finite, axis=0))) if finite.size else 0.0
    tol = 0.01 * max(extent, 1e-9)

    fig = _new_figure((13.0, 5.6 + _header_height(title, subtitle)))
    top = _header(fig, title, subtitle)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0))
    ax_path = fig.add_subplot(grid[:, 0])
    ax_x = fig.add_subplot(grid[0, 1])
    ax_z = fig.add_subplot(grid[1, 1], sharex=ax_x)
    _foot_path_panel(ax_path, t, feet, names, tol, end_q, joint_names)
    _foot_time_panels(ax_x, ax_z, t, feet, names, tol)
    fig.text(0.995, 0.005, f"t = {t[0]:.2f} .. {t[-1]:.2f} s, {num_t} samples",
             ha="right", va="bottom", fontsize=7, color="0.35")
    fig.tight_layout(rect=(0.0, 0.2 / fig.get_figheight(), 1.0, top))
    return _save(fig, path)
