"""Plots of a planned gait: joint angle targets over time, the gait diagram
(stance bars per leg) and swing curves in the hip frame (x forward, z down, so the
vertical axis is inverted).

The gait diagram takes any contact pattern: the planner's schedule, contacts
measured in simulation, or both.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from quad_jax.gait.gaits import LEG_NAMES
from quad_jax.jobs.plots.style import (
    LEG_COLORS,
    LEG_LABELS,
    _default_joint_names,
    _header,
    _header_height,
    _labels_for,
    _leg_style,
    _new_figure,
    _save,
)
from quad_jax.jobs.plots.timeline import _as_time, _contact_bars, _sample_edges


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
