"""Figure helpers shared by the plot modules: figure creation and saving, the
title header, and the legs' colours, line styles and labels.

Figures are built with :class:`matplotlib.figure.Figure` and the Agg canvas directly,
so nothing here touches pyplot's global state or the user's backend; :func:`_save`
writes the image atomically and releases the figure.

Titles: most figures take a ``title`` and an optional ``subtitle`` (the rollout
plots: which rollout they show, e.g. ``"nominal model, no push, 5.0 s"``). Both are
written in a band of fixed height (inches) at the top of the figure by
:func:`_header`, and the axes are laid out below it, so the lines never collide
with axis labels whatever the figure's size.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quad_jax.core.files import atomic_path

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


def _default_joint_names(num_joints: int) -> list:
    if num_joints == 2:
        return ["hip pitch q1", "knee q2"]
    if num_joints == 3:
        return ["abduction q0", "hip pitch q1", "knee q2"]
    return [f"joint {j}" for j in range(num_joints)]
