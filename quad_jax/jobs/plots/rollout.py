"""Rollout plots, from simulated logs (a ``RolloutLog._asdict()`` or the arrays
of ``log.npz``): the base trajectory with forward velocity and attitude, joint
tracking with the torques against their limits, and foot heights with the contact
phases; plus the helpers that read the log, pick the scored samples and shade the
warm-up (not scored) and the time after a fall.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from quad_jax.gait.gaits import LEG_NAMES
from quad_jax.jobs.plots.style import (
    LEG_COLORS,
    LEG_LABELS,
    _default_joint_names,
    _header,
    _header_height,
    _labels_for,
    _new_figure,
    _save,
)
from quad_jax.jobs.plots.timeline import _as_time, _contact_bars, _sample_edges

# Shading of the warm-up (not scored) and of the time after a fall.
_WARMUP_STYLE = dict(color="gold", alpha=0.22, linewidth=0)
_FALL_STYLE = dict(color="0.6", alpha=0.25, linewidth=0)
WARMUP_LABEL = "warm-up (not scored)"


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

    Same rule as :func:`quad_jax.sim.metrics.rollout_metrics` (``t > warmup + dt / 2`` and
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
