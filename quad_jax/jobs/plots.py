"""Result plots: foot trajectories, joint angles, gait diagrams and swing curves.

Plotting only: every function takes plain arrays / dicts (NumPy or JAX) that
were computed elsewhere, writes one image and returns its path. Figures are
built with :class:`matplotlib.figure.Figure` and the Agg canvas directly, so
nothing here touches pyplot's global state or the user's backend: the module
works headless (CI, MJX workers) and in notebooks alike, and each figure is
released after it is saved.

Frames follow the tutorial: hip frame with x forward and z DOWN, so every plot
of foot positions inverts its vertical axis (deeper = lower on the page).

Titles: most figures take a ``title`` and an optional ``subtitle`` (the rollout
plots: which rollout they show, e.g. ``"nominal model, no push, 5.0 s"``). Both are
written in a band of fixed height (inches) at the top of the figure by
:func:`_header`, and the axes are laid out below it, so the lines never collide
with axis labels whatever the figure's size.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, MaxNLocator, NullFormatter

from quad_jax.core.files import atomic_path
from quad_jax.gait.gaits import LEG_NAMES

# Legend labels of the four legs, in leg order 0 FR, 1 FL, 2 RR, 3 RL.
LEG_LABELS = ("FR (front right)", "FL (front left)", "RR (rear right)", "RL (rear left)")
# The tutorial's colours, in leg order.
LEG_COLORS = ("tab:red", "tab:blue", "tab:green", "tab:orange")
# Line styles that keep legs with identical curves (trot: FR = RL, FL = RR) visible.
_LEG_STYLES = (
    dict(linestyle="-", linewidth=4.0, alpha=0.45),
    dict(linestyle="-", linewidth=2.6, alpha=0.55),
    dict(linestyle="--", linewidth=1.8, alpha=0.95),
    dict(linestyle=":", linewidth=2.2, alpha=0.95),
)
_DPI = 120
# Heights (inches) of the title and subtitle lines written by _header.
_TITLE_IN = 0.40
_SUBTITLE_IN = 0.25
# Shading of the warm-up (not scored) and of the time after a fall.
_WARMUP_STYLE = dict(color="gold", alpha=0.22, linewidth=0)
_FALL_STYLE = dict(color="0.6", alpha=0.25, linewidth=0)
WARMUP_LABEL = "warm-up (not scored)"


def _new_figure(figsize) -> Figure:
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=_DPI, format=path.suffix.lstrip(".") or "png")
    fig.clear()
    return path


def _header_height(title, subtitle) -> float:
    """Inches that :func:`_header` takes at the top of a figure."""
    return (_TITLE_IN if title else 0.05) + (_SUBTITLE_IN if subtitle else 0.0)


def _header(fig: Figure, title, subtitle=None) -> float:
    """Write ``title`` and, under it, a smaller grey ``subtitle`` at the top of ``fig``.

    The lines are plain figure texts placed a fixed number of inches below the top
    edge (``tight_layout`` does not move them).

    Returns:
      The top of the area left for the axes, as a figure fraction: pass it as
      ``fig.tight_layout(rect=(0, 0, 1, top))``.
    """
    height = fig.get_figheight()
    if title:
        fig.text(0.5, 1.0 - 0.08 / height, title, ha="center", va="top", fontsize=12)
    if subtitle:
        y = (_TITLE_IN if title else 0.05) + 0.01
        fig.text(0.5, 1.0 - y / height, subtitle, ha="center", va="top", fontsize=9,
                 color="0.3", style="italic")
    return 1.0 - _header_height(title, subtitle) / height


def _leg_style(i: int) -> dict:
    style = dict(_LEG_STYLES[i % len(_LEG_STYLES)])
    style["color"] = LEG_COLORS[i % len(LEG_COLORS)]
    return style


def _labels_for(labels: Sequence[str] | None, n: int, default: Sequence[str]) -> list:
    if labels is None:
        labels = default if n == len(default) else [f"leg{i}" for i in range(n)]
    labels = list(labels)
    if len(labels) != n:
        raise ValueError(f"got {len(labels)} labels for {n} legs")
    return labels


def _as_time(t, n: int) -> np.ndarray:
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.shape[0] != n:
        raise ValueError(f"t has {t.shape[0]} samples but the data has {n}")
    return t


def _default_joint_names(num_joints: int) -> list:
    if num_joints == 2:
        return ["hip pitch q1", "knee q2"]
    if num_joints == 3:
        return ["abduction q0", "hip pitch q1", "knee q2"]
    return [f"joint {j}" for j in range(num_joints)]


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


def plot_joint_angles(t, q, path, joint_names=None, labels=LEG_LABELS,
                      title="Joint angle targets") -> Path:
    """Joint angles over time: one subplot per joint type, one line per leg.

    Args:
      t: sample times ``(T,)``, s.
      q: joint angles ``(T, L, J)``, rad.
      path: output image file.
      joint_names: one name per joint type (default hip pitch / knee).
      labels: one legend label per leg.
      title: figure title.

    Returns:
      The saved path.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 3:
        raise ValueError(f"q must have shape (T, legs, joints), got {q.shape}")
    num_t, num_legs, num_joints = q.shape
    t = _as_time(t, num_t)
    labels = _labels_for(labels, num_legs, LEG_LABELS)
    names = list(joint_names) if joint_names is not None else _default_joint_names(num_joints)
    if len(names) != num_joints:
        raise ValueError(f"got {len(names)} joint names for {num_joints} joints")

    fig = _new_figure((9.0, 2.6 * num_joints + 0.8))
    axes = fig.subplots(num_joints, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        for i in range(num_legs):
            ax.plot(t, q[:, i, j], label=labels[i], **_leg_style(i))
        ax.set_ylabel(f"{names[j]} / rad")
        ax.grid(True, linestyle="--", alpha=0.6)
    fig.suptitle(title)
    axes[0].legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8,
                   ncol=min(num_legs, 4), frameon=False)
    axes[-1].set_xlabel("time / s")
    fig.tight_layout()
    return _save(fig, path)


def _runs(mask: np.ndarray):
    """Start/stop indices (stop exclusive) of the True runs of a 1-D bool array."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges[0::2], edges[1::2]


def _sample_edges(t: np.ndarray) -> np.ndarray:
    """Left edges of the samples plus the right edge of the last one."""
    if t.shape[0] == 1:
        return np.array([t[0], t[0] + 1.0])
    dt_last = t[-1] - t[-2]
    return np.concatenate([t, [t[-1] + dt_last]])


def _contact_bars(t_edges, mask):
    starts, stops = _runs(mask)
    return [(t_edges[a], t_edges[b] - t_edges[a]) for a, b in zip(starts, stops)]


def plot_gait_diagram(t, contacts, path, title="Gait diagram (bars: stance, gaps: swing)",
                      labels=None, reference=None, reference_label="planned",
                      contacts_label="stance", subtitle=None) -> Path:
    """Stance bars per leg over time (FR at the top), swing left blank.

    Works for any contact pattern: the planner's schedule, contacts measured in
    simulation, or both (pass the planned pattern as ``reference`` to draw it as
    outlined bars behind the filled ones).

    Args:
      t: sample times ``(T,)``, s; sample ``k`` covers ``[t[k], t[k+1])``.
      contacts: ``(T, L)`` booleans (or anything ``> 0`` for contact, e.g.
        contact forces), True = stance.
      path: output image file.
      title: figure title.
      labels: one row label per leg (default FR, FL, RR, RL).
      reference: optional second ``(T, L)`` pattern drawn as outlines.
      reference_label: legend label of the reference.
      contacts_label: legend label of ``contacts``.
      subtitle: optional line under the title (e.g. which rollout the contacts are from).

    Returns:
      The saved path.
    """
    c = np.asarray(contacts)
    if c.ndim != 2:
        raise ValueError(f"contacts must have shape (T, legs), got {c.shape}")
    c = c > 0 if c.dtype != bool else c
    num_t, num_legs = c.shape
    t = _as_time(t, num_t)
    labels = _labels_for(labels, num_legs, LEG_NAMES)
    ref = None
    if reference is not None:
        ref = np.asarray(reference)
        ref = ref > 0 if ref.dtype != bool else ref
        if ref.shape != c.shape:
            raise ValueError(f"reference has shape {ref.shape}, contacts {c.shape}")
    edges = _sample_edges(t)

    fig = _new_figure((9.0, 0.55 * num_legs + 1.6 + _header_height(title, subtitle)))
    top = _header(fig, title, subtitle)
    ax = fig.add_subplot()
    height = 0.6
    for i in range(num_legs):
        y = num_legs - 1 - i  # first leg on top
        color = LEG_COLORS[i % len(LEG_COLORS)]
        if ref is not None:
            ax.broken_barh(_contact_bars(edges, ref[:, i]), (y - 0.4, 0.8), facecolors="none",
                           edgecolors="0.25", linewidth=1.0, linestyle="--",
                           label=reference_label if i == 0 else None)
        ax.broken_barh(_contact_bars(edges, c[:, i]), (y - height / 2, height), facecolors=color,
                       alpha=0.85, label=contacts_label if i == 0 else None)
        duty = float(np.mean(c[:, i]))
        ax.text(1.005, (y + 0.5) / num_legs, f"{100 * duty:.0f}% stance", transform=ax.transAxes,
                va="center", ha="left", fontsize=8, color=color)
    ax.set_yticks(range(num_legs))
    ax.set_yticklabels(labels[::-1])
    ax.set_ylim(-0.6, num_legs - 0.4)
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel("time / s")
    ax.grid(True, axis="x", linestyle="--", alpha=0.6)
    bottom = 0.0
    if ref is not None:
        fig.legend(loc="lower center", ncol=2, fontsize=8, frameon=False)
        bottom = 0.3 / fig.get_figheight()
    fig.tight_layout(rect=(0.0, bottom, 1.0, top))
    return _save(fig, path)


def plot_swing_curves(curves: Mapping[str, object], path,
                      control_points: Mapping[str, object] | None = None,
                      title="Swing foot trajectories (z down)", ground_z=None) -> Path:
    """Compare swing curves (e.g. before / after optimisation) in the hip frame.

    Args:
      curves: name -> ``(S, 2)`` array of ``(x, z)`` points (x forward, z down, m).
      path: output image file.
      control_points: optional name -> ``(N, 2)`` control polygon, drawn with the
        colour of the curve of the same name (or its own colour if none).
      title: figure title.
      ground_z: optional stance depth, drawn as a horizontal reference line.

    Returns:
      The saved path.
    """
    if not curves:
        raise ValueError("curves must hold at least one named (S, 2) curve")
    fig = _new_figure((8.0, 5.5))
    ax = fig.add_subplot()
    colors = {}
    palette = [f"C{k}" for k in range(10)]
    for k, (name, pts) in enumerate(curves.items()):
        pts = np.asarray(pts, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"curve {name!r} must have shape (S, 2) as (x, z), got {pts.shape}")
        colors[name] = palette[k % len(palette)]
        ax.plot(pts[:, 0], pts[:, 1], color=colors[name], linewidth=2.2, label=name)
    for k, (name, pts) in enumerate((control_points or {}).items()):
        pts = np.asarray(pts, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"control points {name!r} must have shape (N, 2), got {pts.shape}")
        color = colors.get(name, palette[(len(colors) + k) % len(palette)])
        ax.plot(pts[:, 0], pts[:, 1], linestyle=":", marker="o", markersize=4, linewidth=1.0,
                color=color, alpha=0.8, label=f"{name} control points")
    if ground_z is not None:
        ax.axhline(float(ground_z), color="0.3", linewidth=1.0, linestyle="--",
                   label="stance depth")
    ax.set_xlabel("x / m (forward)")
    ax.set_ylabel("z / m (down)")
    ax.set_title(title)
    ax.invert_yaxis()
    ax.grid(True, linestyle="--", alpha=0.6)
    ax.legend(fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# Rollout plots (simulated logs: a RolloutLog._asdict() or the arrays of log.npz)
# --------------------------------------------------------------------------------------


def _log_array(log_dict, key: str) -> np.ndarray:
    if key not in log_dict:
        raise KeyError(f"rollout log has no {key!r} (keys: {', '.join(sorted(log_dict))})")
    return np.asarray(log_dict[key])


def _log_valid(log_dict):
    """The log's ``valid`` flags as a bool array, or None when it has none."""
    valid = log_dict.get("valid") if hasattr(log_dict, "get") else None
    return None if valid is None else np.asarray(valid, dtype=bool).reshape(-1)


def _shade_fall(ax, t: np.ndarray, valid, label: bool = True) -> bool:
    """Grey out the part of a rollout after a fall (``valid`` False); True if there is one."""
    if valid is None:
        return False
    invalid = ~np.asarray(valid, dtype=bool)
    if not invalid.any():
        return False
    edges = _sample_edges(t)
    first = int(np.argmax(invalid))
    ax.axvspan(edges[first], edges[-1], label="after fall" if label else None, **_FALL_STYLE)
    return True


def _shade_warmup(ax, t: np.ndarray, warmup: float, label: bool = True) -> bool:
    """Shade ``[min(0, t[0]), warmup]``, the warm-up the metrics leave out; True if drawn."""
    if not warmup or warmup <= 0 or t.size == 0:
        return False
    ax.axvspan(min(0.0, float(t[0])), float(warmup), label=WARMUP_LABEL if label else None,
               **_WARMUP_STYLE)
    return True


def _scored_mask(t: np.ndarray, valid, warmup: float) -> np.ndarray:
    """Samples the rollout metrics count: after the warm-up and before a fall.

    Same rule as :func:`quad_jax.sim.rollout.rollout_metrics` (``t > warmup + dt / 2`` and
    ``valid``), with ``dt`` the median sample spacing.
    """
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    mask = t > float(warmup) + 0.5 * dt
    return mask & valid if valid is not None else mask


def _forward_velocity(log_dict, pos: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Forward (world x) base velocity: the log's ``base_vel`` (finite differences of
    the base position per control step), else the gradient of ``base_pos`` x."""
    if "base_vel" in log_dict:
        return np.asarray(log_dict["base_vel"], dtype=float).reshape(t.shape[0], -1)[:, 0]
    if t.shape[0] < 2:
        return np.zeros(t.shape[0])
    return np.gradient(pos[:, 0], t)


def _velocity_panel(ax, t, v, commanded_speed, scored) -> None:
    """Forward velocity, its mean over the scored samples, and the commanded speed.

    With ``base_vel`` from the log the scored mean equals the rollout metric
    ``mean_forward_velocity`` (distance over scored time).
    """
    ax.axhline(0.0, color="0.3", linewidth=0.7)  # keeps 0 in view: no offset-scaled axis
    ax.plot(t, v, color="C0", linewidth=1.1, label="forward velocity")
    if scored.any():
        mean = float(np.mean(v[scored]))
        ax.hlines(mean, t[scored][0], t[scored][-1], colors="k", linewidth=1.8,
                  label=f"scored mean {mean:.2f} m/s")
    if commanded_speed is not None:
        ax.axhline(float(commanded_speed), color="tab:red", linestyle="--", linewidth=1.3,
                   label=f"commanded {float(commanded_speed):.2f} m/s")


def plot_base_trajectory(log_dict, path, free_base: bool | None = None,
                         title="Base trajectory", commanded_speed: float | None = None,
                         warmup: float = 0.0, subtitle: str | None = None) -> Path:
    """Base position (x, [y,] z), forward velocity and attitude (pitch [, roll, yaw]).

    Rows, sharing the time axis: x; forward velocity with its scored mean (after the
    warm-up, before a fall) and the commanded speed; [y;] z; angles. The warm-up
    (``t < warmup``) is shaded in yellow and labelled "warm-up (not scored)", the
    time after a fall in grey; their legend entries are on the first row. Legends sit
    to the right of their rows, off the data.

    Args:
      log_dict: rollout log with ``t`` ``(T,)``, ``base_pos`` ``(T, 3)``, ``base_rpy``
        ``(T, 3)``; optional ``base_vel`` ``(T, 3)`` (else the velocity is the
        gradient of ``base_pos`` x) and ``valid`` ``(T,)`` (shades the time after a fall).
      path: output image file.
      free_base: plot y, roll and yaw too; default: when any of them is non-zero
        (a free 3-D base rather than a sagittal-plane one).
      title: figure title.
      commanded_speed: commanded forward speed, m/s, drawn as a dashed line.
      warmup: seconds at the start that the metrics leave out (``SimConfig.warmup``).
      subtitle: optional line under the title: which rollout this is.

    Returns:
      The saved path.
    """
    pos = _log_array(log_dict, "base_pos").astype(float)
    rpy = _log_array(log_dict, "base_rpy").astype(float)
    t = _as_time(_log_array(log_dict, "t"), pos.shape[0])
    valid = _log_valid(log_dict)
    if free_base is None:
        free_base = bool(np.any(np.abs(pos[:, 1] - pos[0, 1]) > 1e-9)
                         or np.any(np.abs(rpy[:, [0, 2]]) > 1e-6))
    rows = [("x / m (forward)", [(pos[:, 0], "x", "C0")]), ("forward velocity / m/s", None)]
    if free_base:
        rows.append(("y / m (left)", [(pos[:, 1], "y", "C1")]))
    rows.append(("z / m (height)", [(pos[:, 2], "z", "C2")]))
    angles = [(rpy[:, 1], "pitch", "C3")]
    if free_base:
        angles += [(rpy[:, 0], "roll", "C4"), (rpy[:, 2], "yaw", "C5")]
    rows.append(("angle / rad", angles))
    scored = _scored_mask(t, valid, warmup)

    fig = _new_figure((11.0, 2.0 * len(rows) + 0.7 + _header_height(title, subtitle)))
    top = _header(fig, title, subtitle)
    axes = fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0]
    for k, (ax, (ylabel, series)) in enumerate(zip(axes, rows)):
        if series is None:
            _velocity_panel(ax, t, _forward_velocity(log_dict, pos, t), commanded_speed, scored)
        else:
            for values, label, color in series:
                ax.plot(t, values, color=color, linewidth=1.6, label=label)
        _shade_warmup(ax, t, warmup, label=k == 0)
        _shade_fall(ax, t, valid, label=k == 0)
        ax.set_ylabel(ylabel, fontsize=9)
        ax.grid(True, linestyle="--", alpha=0.6)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    axes[-1].set_xlabel("time / s")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top))
    return _save(fig, path)


_TAU_RAW_STYLE = dict(color="tab:purple", linewidth=1.0, linestyle=(0, (4, 2)))
_LIMIT_STYLE = dict(color="k", linewidth=1.0, linestyle=":")


def _peak(*arrays) -> float:
    """Largest finite ``|value|`` of the arrays (0 if none)."""
    values = np.concatenate([np.abs(np.ravel(a)) for a in arrays if a is not None])
    values = values[np.isfinite(values)]
    return float(values.max()) if values.size else 0.0


def _torque_panel(ax, t, tau, tau_raw, limit: float, color, sel) -> None:
    """Applied torque (solid, leg colour) with the PD output dashed on top of it.

    The axis spans 1.15 x the largest |torque| of the samples ``sel`` (the scored /
    pre-fall ones), so small signals fill the panel; the limit is drawn as dotted
    lines only when it is inside that range. A note above the panel (right) gives the
    limit (``(off scale)`` when not drawn) and the share of samples at the limit.
    """
    ax.plot(t, tau, color=color, linewidth=1.8, zorder=2)
    if tau_raw is not None:
        ax.plot(t, tau_raw, zorder=3, **_TAU_RAW_STYLE)
    raw_sel = tau_raw[sel] if tau_raw is not None else None
    peak = _peak(tau[sel], raw_sel)
    if peak <= 0.0:
        peak = limit if np.isfinite(limit) and limit > 0 else 1.0
    half = 1.15 * peak
    ax.set_ylim(-half, half)
    shown = bool(np.isfinite(limit) and limit <= half)
    if shown:
        for sign in (1, -1):
            ax.axhline(sign * limit, zorder=1, **_LIMIT_STYLE)
    note = f"limit \u00b1{limit:g} N m" + ("" if shown else " (off scale)")
    judged = raw_sel if raw_sel is not None else tau[sel]
    if judged.size and np.isfinite(limit):
        at_limit = float(np.mean(np.abs(judged) >= limit * (1.0 - 1e-6)))
        if at_limit > 0.0:
            note += f", at limit {100.0 * at_limit:.0f} % of steps"
    ax.set_title(note, loc="right", fontsize=6.5, color="0.25", pad=2.0)


def _joint_tracking_legend(fig, top: float, has_raw: bool, fell: bool) -> float:
    """One figure legend for all panels, under the header; returns the new top."""
    legs = lambda lw: tuple(Line2D([], [], color=c, linewidth=lw) for c in LEG_COLORS)  # noqa: E731
    handles = [legs(1.5), Line2D([], [], color="k", linewidth=1.0, linestyle="--"), legs(1.8)]
    labels = ["q measured", "q_des target", "tau applied"]
    if has_raw:
        handles.append(Line2D([], [], **_TAU_RAW_STYLE))
        labels.append("PD output before limit (tau_raw)")
    handles.append(Line2D([], [], **_LIMIT_STYLE))
    labels.append("torque limit")
    if fell:
        handles.append(Patch(label="after fall", **_FALL_STYLE))
        labels.append("after fall")
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, top), ncol=len(labels),
               fontsize=8, frameon=False, handlelength=3.0,
               handler_map={tuple: HandlerTuple(ndivide=None, pad=0.0)})
    return top - 0.35 / fig.get_figheight()


def plot_joint_tracking(log_dict, path, limits, joint_names=None, leg_names=None,
                        title="Joint tracking and torques", subtitle: str | None = None) -> Path:
    """Measured vs desired joint angles, and torques against their limits, per joint.

    One column per joint of a leg, two rows per leg: angle (``q`` solid in the
    leg's colour, ``q_des`` black dashed) and torque (applied ``tau`` solid in the
    leg's colour, PD output ``tau_raw`` purple dashed on top when given; see
    :func:`_torque_panel` for the scaling and the limit lines). A single legend
    under the title explains the lines.

    Args:
      log_dict: rollout log with ``t``, ``q``, ``q_des``, ``tau`` ``(T, J)`` (``J`` =
        4 legs x joints per leg, leg-major); optional ``tau_raw`` and ``valid``.
      path: output image file.
      limits: torque limits, N m: a scalar or ``(J,)``.
      joint_names: names of the joints within a leg (default by leg size).
      leg_names: row labels of the legs (default FR, FL, RR, RL).
      title: figure title.
      subtitle: optional line under the title: which rollout this is.

    Returns:
      The saved path.
    """
    q = _log_array(log_dict, "q").astype(float)
    q_des = _log_array(log_dict, "q_des").astype(float)
    tau = _log_array(log_dict, "tau").astype(float)
    t = _as_time(_log_array(log_dict, "t"), q.shape[0])
    tau_raw = np.asarray(log_dict["tau_raw"], float) if "tau_raw" in log_dict else None
    valid = _log_valid(log_dict)
    sel = valid if valid is not None and valid.any() else np.ones(t.shape[0], dtype=bool)
    num_j = q.shape[1]
    num_legs = len(LEG_NAMES) if num_j % len(LEG_NAMES) == 0 else 1
    jpl = num_j // num_legs
    limits = np.broadcast_to(np.asarray(limits, dtype=float), (num_j,))
    joint_names = list(joint_names) if joint_names is not None else _default_joint_names(jpl)
    if len(joint_names) != jpl:
        raise ValueError(f"got {len(joint_names)} joint names for {jpl} joints per leg")
    leg_names = _labels_for(leg_names, num_legs, LEG_NAMES if num_legs == 4 else ["leg"])

    fig = _new_figure((3.6 * jpl + 1.0,
                       1.55 * 2 * num_legs + 1.0 + _header_height(title, subtitle)))
    top = _header(fig, title, subtitle)
    fell = valid is not None and not valid.all()
    top = _joint_tracking_legend(fig, top, tau_raw is not None, fell)
    axes = fig.subplots(2 * num_legs, jpl, sharex=True, squeeze=False)
    for leg in range(num_legs):
        color = LEG_COLORS[leg % len(LEG_COLORS)]
        for j in range(jpl):
            k = leg * jpl + j
            ax_q, ax_t = axes[2 * leg, j], axes[2 * leg + 1, j]
            ax_q.plot(t, q[:, k], color=color, linewidth=1.5)
            ax_q.plot(t, q_des[:, k], color="k", linewidth=1.0, linestyle="--")
            _torque_panel(ax_t, t, tau[:, k], None if tau_raw is None else tau_raw[:, k],
                          float(limits[k]), color, sel)
            for ax in (ax_q, ax_t):
                _shade_fall(ax, t, valid, label=False)
                ax.grid(True, linestyle="--", alpha=0.5)
                ax.tick_params(labelsize=7)
            if leg == 0:
                ax_q.set_title(joint_names[j], fontsize=9)
            if j == 0:
                ax_q.set_ylabel(f"{leg_names[leg]}\nangle / rad", fontsize=8)
                ax_t.set_ylabel("torque / N m", fontsize=8)
    for j in range(jpl):
        axes[-1, j].set_xlabel("time / s")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top))
    return _save(fig, path)


def plot_foot_heights(log_dict, path, foot_radius=None, leg_names=None,
                      title="Foot heights (shaded: contact)", subtitle: str | None = None) -> Path:
    """Foot height per leg against time, with the contact phases shaded.

    Args:
      log_dict: rollout log with ``t`` ``(T,)``, ``feet_pos`` ``(T, 4, 3)`` (world) and
        ``contacts`` ``(T, 4)``; optional ``valid``.
      path: output image file.
      foot_radius: scalar or per-leg foot radius, m; subtracted so that 0 is the
        floor (default: plot the foot centre height).
      leg_names: one label per leg (default FR, FL, RR, RL).
      title: figure title.
      subtitle: optional line under the title: which rollout this is.

    Returns:
      The saved path.
    """
    feet = _log_array(log_dict, "feet_pos").astype(float)
    contacts = _log_array(log_dict, "contacts")
    contacts = contacts > 0 if contacts.dtype != bool else contacts
    t = _as_time(_log_array(log_dict, "t"), feet.shape[0])
    valid = _log_valid(log_dict)
    num_legs = feet.shape[1]
    labels = _labels_for(leg_names, num_legs, LEG_LABELS)
    z = feet[..., 2]
    if foot_radius is not None:
        z = z - np.broadcast_to(np.asarray(foot_radius, dtype=float), (num_legs,))
    edges = _sample_edges(t)
    fig = _new_figure((9.0, 1.6 * num_legs + 0.8 + _header_height(title, subtitle)))
    top = _header(fig, title, subtitle)
    axes = fig.subplots(num_legs, 1, sharex=True, squeeze=False)[:, 0]
    high = float(np.nanmax(z)) if z.size else 1.0
    for i, ax in enumerate(axes):
        color = LEG_COLORS[i % len(LEG_COLORS)]
        for k, (start, width) in enumerate(_contact_bars(edges, contacts[:, i])):
            ax.axvspan(start, start + width, color=color, alpha=0.15, linewidth=0,
                       label="contact" if k == 0 else None)
        ax.plot(t, z[:, i], color=color, linewidth=1.6, label="foot height")
        ax.axhline(0.0, color="0.3", linewidth=0.8)
        _shade_fall(ax, t, valid)
        ax.set_ylim(min(-0.005, float(np.nanmin(z[:, i])) - 0.005), max(high, 0.01) * 1.1)
        ax.set_ylabel(f"{labels[i]}\nz / m", fontsize=8)
        ax.grid(True, linestyle="--", alpha=0.5)
        if i == 0:
            ax.legend(fontsize=7, loc="upper right", framealpha=0.9)
    axes[-1].set_xlabel("time / s")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top))
    return _save(fig, path)


# --------------------------------------------------------------------------------------
# Optimisation history
# --------------------------------------------------------------------------------------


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
