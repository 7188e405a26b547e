"""Offscreen video of a rollout: ``qpos`` sequence -> MP4 / GIF with ``mujoco.Renderer``.

Headless OpenGL: MuJoCo picks its GL backend from ``MUJOCO_GL`` when ``mujoco`` is
FIRST imported. This module sets ``MUJOCO_GL=egl`` (unless the variable is already
set) before importing mujoco, which is enough when it is the first importer. When
mujoco was imported earlier without ``MUJOCO_GL`` (e.g. by :mod:`quad_jax.sim.rollout`), its
default (GLFW) needs a display; on a headless machine this module then uses the EGL
context class (else OSMesa) for its renderers instead, without trying GLFW (a
failed GLFW start leaves MuJoCo's GL state unusable for EGL in the same process).

On the project's CPU machines EGL (Mesa llvmpipe, software) works; OSMesa is not
installed -- and with ``MUJOCO_GL=osmesa`` but no libOSMesa, ``import mujoco`` itself
fails (PyOpenGL raises AttributeError), so do not set it there. To force a backend, set
``MUJOCO_GL=egl`` / ``osmesa`` / ``glfw`` in the environment before starting Python.
Software rendering spends most of a frame on multisampling and the shadow map, so the
renderers here draw without multisampling and with a shadow map of at most
:data:`SHADOW_SIZE` pixels (``experiments/bench_render.py`` times both). If no backend works, :func:`render_video`
raises :class:`RenderError` (a ``RuntimeError``); callers skip the video with a
warning.

Text overlay: :func:`render_video` / :func:`iter_frames` take an optional
``overlay(i) -> str`` called with the index ``i`` into ``qpos_seq`` of each frame;
its text is drawn in a corner by :func:`draw_text_overlay`, a pure NumPy / Pillow
function on an RGB frame (no OpenGL). :func:`time_speed_overlay` builds the usual one,
``"t = 1.23 s  v = 0.98 m/s"``, from a rollout log's times and forward velocities.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import os
import warnings
from pathlib import Path
from typing import Callable, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")  # must precede the first `import mujoco`

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from quad_jax.core.files import atomic_path  # noqa: E402

_HEADLESS_BACKENDS = ("egl", "osmesa")
MULTISAMPLES = 0  # offscreen multisampling of the renderers (MuJoCo's default: 4)
SHADOW_SIZE = 1024  # their shadow map's size at most, pixels (MuJoCo's default: 4096)
_working_context_cls = None  # the GL context class that worked, once known
_backend_name = None


class RenderError(RuntimeError):
    """No OpenGL backend could create an offscreen context."""


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _gl_module():
    from mujoco.rendering.classic import gl_context

    return gl_context


def _loaded_backend() -> str:
    """Name of the backend mujoco chose at import: 'egl', 'osmesa', 'glfw', ... or ''."""
    cls = getattr(_gl_module(), "GLContext", None)
    if cls is None:
        return ""
    mod = getattr(cls, "__module__", "") or ""
    for name in ("egl", "osmesa", "glfw", "cgl", "wgl"):
        if name in mod.split("."):
            return name
    return mod


def _context_candidates():
    """(name, GLContext class) pairs to try, in order."""
    loaded = _loaded_backend()
    gl = _gl_module()
    requested = os.environ.get("MUJOCO_GL", "").lower().strip()
    candidates = []
    if loaded in _HEADLESS_BACKENDS or _has_display() or requested == loaded:
        candidates.append((loaded, gl.GLContext))
    if loaded not in _HEADLESS_BACKENDS:
        for name in _HEADLESS_BACKENDS:
            try:
                if name == "egl":
                    from mujoco.egl import GLContext as cls
                else:
                    from mujoco.osmesa import GLContext as cls
            except Exception:  # noqa: BLE001 - missing library / platform clash
                continue
            candidates.append((name, cls))
    return candidates


@contextlib.contextmanager
def _use_context_class(cls):
    """Let ``mujoco.Renderer`` create its GL context with ``cls``."""
    gl = _gl_module()
    old = getattr(gl, "GLContext", None)
    gl.GLContext = cls
    try:
        yield
    finally:
        gl.GLContext = old


def render_settings(mj_model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``mj_model`` whose visual quality is :data:`MULTISAMPLES` and at most
    :data:`SHADOW_SIZE` (same structure: it renders the original model's ``MjData``)."""
    model = copy.copy(mj_model)
    model.vis.quality.offsamples = MULTISAMPLES
    model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), SHADOW_SIZE)
    return model


def make_renderer(mj_model: mujoco.MjModel, width: int = 640, height: int = 480):
    """A ``mujoco.Renderer`` on a working offscreen GL backend (close it when done), with
    :func:`render_settings`' visual quality.

    Raises:
      RenderError: no backend works (the message lists what was tried).
      ValueError: the image is larger than the model's offscreen buffer.
    """
    global _working_context_cls, _backend_name
    mj_model = render_settings(mj_model)
    if _working_context_cls is not None:
        with _use_context_class(_working_context_cls):
            return mujoco.Renderer(mj_model, height=height, width=width)
    errors = []
    for name, cls in _context_candidates():
        try:
            with _use_context_class(cls):
                renderer = mujoco.Renderer(mj_model, height=height, width=width)
        except ValueError:
            raise
        except Exception as err:  # noqa: BLE001 - GL start-up failures of any kind
            errors.append(f"{name or '?'}: {type(err).__name__}: {err}")
            continue
        _working_context_cls, _backend_name = cls, name
        return renderer
    tried = "; ".join(errors) or "no headless backend could be imported (egl, osmesa)"
    raise RenderError(
        "offscreen rendering is unavailable (no working OpenGL backend; set MUJOCO_GL=egl "
        f"or osmesa with the matching system library installed). Tried: {tried}")


def gl_backend() -> str:
    """Name of the GL backend the renderers use (probes once; raises RenderError)."""
    if _backend_name is None:
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        make_renderer(model, 16, 16).close()
    return _backend_name


def rendering_available() -> bool:
    """True if offscreen rendering works in this process."""
    try:
        gl_backend()
    except RenderError:
        return False
    return True


def _camera(mj_model: mujoco.MjModel, camera, track_body: int | None):
    """A camera id / name for ``update_scene``, or a tracking MjvCamera fallback."""
    if isinstance(camera, mujoco.MjvCamera):
        return camera
    if isinstance(camera, str) and mujoco.mj_name2id(
            mj_model, mujoco.mjtObj.mjOBJ_CAMERA, camera) >= 0:
        return camera
    if isinstance(camera, int) and 0 <= camera < mj_model.ncam:
        return camera
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = 1 if track_body is None else int(track_body)
    cam.distance = max(1.5, 3.0 * float(mj_model.stat.extent))
    cam.azimuth, cam.elevation = 90.0, -15.0
    return cam


def frame_indices(num_samples: int, fps_in: float, fps: float) -> np.ndarray:
    """Sample indices of a ``fps_in`` sequence that show it at ``fps`` (subsampled)."""
    if num_samples <= 0:
        raise ValueError("no states to render (empty qpos sequence)")
    duration = num_samples / float(fps_in)
    num_frames = max(1, int(np.floor(duration * fps + 1e-9)))
    idx = np.round(np.arange(num_frames) * (fps_in / fps)).astype(int)
    return np.clip(idx, 0, num_samples - 1)


# --------------------------------------------------------------------------------------
# Text overlay (pure functions on RGB frames: no OpenGL needed)
# --------------------------------------------------------------------------------------

_CORNERS = ("top-left", "top-right", "bottom-left", "bottom-right")


@functools.lru_cache(maxsize=8)
def _font(size: int):
    """Pillow's bundled font at ``size`` px (its fixed bitmap font without FreeType)."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except (TypeError, ImportError, OSError):  # Pillow < 10.1 or no FreeType
        return ImageFont.load_default()


def draw_text_overlay(frame, text: str, corner: str = "top-left",
                      font_size: int | None = None) -> np.ndarray:
    """A copy of an RGB frame with ``text`` in white on a translucent black box.

    Args:
      frame: ``(H, W, 3)`` (or ``(H, W, 4)``, alpha dropped) ``uint8`` image.
      text: the text; may hold several lines. Empty: the frame is returned
        unchanged (as a copy).
      corner: where the box goes: ``top-left``, ``top-right``, ``bottom-left`` or
        ``bottom-right``.
      font_size: text height in pixels (default ``max(10, H // 24)``).

    Returns:
      A new ``(H, W, 3)`` ``uint8`` array; parts of the box beyond the frame are cut off.
    """
    from PIL import Image, ImageDraw

    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.dtype != np.uint8:
        raise ValueError(f"frame must be an (H, W, 3) uint8 image, got {arr.shape} {arr.dtype}")
    if corner not in _CORNERS:
        raise ValueError(f"corner must be one of {', '.join(_CORNERS)}, got {corner!r}")
    rgb = np.ascontiguousarray(arr[..., :3])
    if not text:
        return rgb.copy()
    height, width = rgb.shape[:2]
    size = int(font_size) if font_size else max(10, height // 24)
    font = _font(size)
    layer = Image.new("RGBA", (width, height), (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    left, top, right, bottom = draw.multiline_textbbox((0, 0), text, font=font)
    pad = max(2, size // 4)
    box_w, box_h = right - left + 2 * pad, bottom - top + 2 * pad
    x0 = pad if corner.endswith("left") else width - box_w - pad
    y0 = pad if corner.startswith("top") else height - box_h - pad
    draw.rectangle((x0, y0, x0 + box_w, y0 + box_h), fill=(0, 0, 0, 150))
    draw.multiline_text((x0 + pad - left, y0 + pad - top), text, font=font,
                        fill=(255, 255, 255, 255))
    out = Image.alpha_composite(Image.fromarray(rgb).convert("RGBA"), layer)
    return np.asarray(out.convert("RGB"))


def _trailing_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` samples up to each one (fewer at the start)."""
    csum = np.concatenate([[0.0], np.cumsum(values)])
    idx = np.arange(values.shape[0])
    start = np.maximum(idx + 1 - window, 0)
    return (csum[idx + 1] - csum[start]) / (idx + 1 - start)


def time_speed_overlay(t: Sequence[float], speed: Sequence[float], window_s: float = 0.2,
                       commanded_speed: float | None = None,
                       warmup: float = 0.0) -> Callable[[int], str]:
    """Overlay text function for :func:`render_video`: ``"t = 1.23 s  v = 0.98 m/s"``.

    Args:
      t: time of each sample of ``qpos_seq`` (e.g. ``RolloutLog.t``), s.
      speed: forward velocity of each sample (e.g. ``RolloutLog.base_vel[:, 0]``), m/s.
      window_s: the speed shown is the trailing mean over this many seconds (a
        trotting base's instantaneous speed swings within each step); 0 shows the
        raw sample.
      commanded_speed: when given, ``"  (commanded 1.00 m/s)"`` is appended.
      warmup: while ``t < warmup``, ``"  warm-up"`` is appended (metrics leave it out).

    Returns:
      ``overlay(i) -> str`` for sample index ``i``.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    v = np.asarray(speed, dtype=float).reshape(-1)
    if t.shape != v.shape:
        raise ValueError(f"t has {t.shape[0]} samples but speed has {v.shape[0]}")
    dt = float(np.median(np.diff(t))) if t.shape[0] > 1 else 0.0
    window = max(1, int(round(window_s / dt))) if dt > 0 and window_s > 0 else 1
    v = _trailing_mean(v, window)
    tail = f"  (commanded {commanded_speed:.2f} m/s)" if commanded_speed is not None else ""

    def overlay(i: int) -> str:
        text = f"t = {t[i]:.2f} s  v = {v[i]:.2f} m/s{tail}"
        return text + ("  warm-up" if t[i] < warmup else "")

    return overlay


def iter_frames(mj_model: mujoco.MjModel, qpos_seq, fps_in: float, fps: float = 30,
                width: int = 640, height: int = 480, camera="track",
                track_body: int | None = None, progress: bool = False,
                overlay: Callable[[int], str] | None = None):
    """Yield RGB frames ``(height, width, 3)`` of ``qpos_seq`` subsampled to ``fps``.

    The renderer is created on the first frame and closed when the generator finishes
    or is closed. ``overlay``, when given, is called with the index into ``qpos_seq``
    of each frame and its text drawn top left (:func:`draw_text_overlay`).
    """
    qpos_seq = np.asarray(qpos_seq, dtype=float)
    if qpos_seq.ndim != 2 or qpos_seq.shape[1] != mj_model.nq:
        raise ValueError(f"qpos_seq must have shape (T, nq={mj_model.nq}), got {qpos_seq.shape}")
    idx = frame_indices(len(qpos_seq), fps_in, fps)
    data = mujoco.MjData(mj_model)
    cam = _camera(mj_model, camera, track_body)
    renderer = make_renderer(mj_model, width, height)
    bar = None
    try:
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(idx), desc="rendering frames", unit="frame")
        for i in idx:
            data.qpos[:] = qpos_seq[i]
            mujoco.mj_forward(mj_model, data)
            renderer.update_scene(data, camera=cam)
            frame = renderer.render()
            yield frame if overlay is None else draw_text_overlay(frame, overlay(int(i)))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        renderer.close()


def render_frames(mj_model: mujoco.MjModel, qpos_seq, fps_in: float, fps: float = 30,
                  width: int = 640, height: int = 480, camera="track",
                  track_body: int | None = None, progress: bool = False,
                  overlay: Callable[[int], str] | None = None) -> np.ndarray:
    """RGB frames ``(F, height, width, 3)`` of ``qpos_seq`` subsampled to ``fps``
    (``overlay``: see :func:`iter_frames`)."""
    frames = list(iter_frames(mj_model, qpos_seq, fps_in, fps, width, height, camera,
                              track_body, progress, overlay))
    return np.stack(frames) if frames else np.zeros((0, height, width, 3), np.uint8)


def render_video(mj_model: mujoco.MjModel, qpos_seq, fps_in: float, path, fps: int = 30,
                 width: int = 640, height: int = 480, camera="track",
                 track_body: int | None = None, progress: bool = False,
                 overlay: Callable[[int], str] | None = None) -> Path:
    """Render a ``qpos`` sequence to a video file.

    Args:
      mj_model: the model the states belong to.
      qpos_seq: ``(T, nq)`` states sampled at ``fps_in`` Hz (e.g. ``RolloutLog.qpos``
        at the control rate).
      fps_in: sample rate of ``qpos_seq``, Hz.
      path: output file; ``.gif`` writes a GIF, anything else an MP4 (H.264 through
        imageio-ffmpeg's bundled ffmpeg).
      fps: video frame rate; the states are subsampled to it.
      width, height: image size in pixels (at most the model's offscreen buffer).
      camera: a camera name or id of the model (default ``"track"``), or an
        ``MjvCamera``; if the model has no such camera, a camera tracking
        ``track_body`` (default body 1, the base) is used.
      track_body: body id for the fallback tracking camera.
      progress: show a tqdm bar while rendering.
      overlay: optional ``overlay(i) -> str``, called with the index into
        ``qpos_seq`` of each frame; the text is drawn top left of the frame, e.g.
        ``time_speed_overlay(log.t, log.base_vel[:, 0])`` for
        ``"t = 1.23 s  v = 0.98 m/s"``.

    Returns:
      The written path.

    Raises:
      RenderError: no OpenGL backend works on this machine.
    """
    import imageio.v2 as imageio

    path = Path(path)
    frames = iter_frames(mj_model, qpos_seq, fps_in, fps, width, height, camera,
                         track_body, progress, overlay)
    first = next(frames)  # creates the renderer: fails before any file is opened
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, warnings.catch_warnings():
        # imageio-ffmpeg starts ffmpeg with subprocess (fork + exec at once, on the first
        # frame); JAX's "os.fork() is incompatible with multithreaded code" does not apply.
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called")
        if path.suffix.lower() == ".gif":
            writer = imageio.get_writer(tmp, mode="I", duration=1000.0 / fps, loop=0)
        else:
            writer = imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7,
                                        macro_block_size=8, ffmpeg_log_level="error")
        try:
            writer.append_data(first)
            for frame in frames:
                writer.append_data(frame)
        finally:
            frames.close()
            writer.close()
    return path


__all__ = ["RenderError", "render_video", "render_frames", "iter_frames", "make_renderer",
           "render_settings", "gl_backend",
           "rendering_available", "frame_indices", "draw_text_overlay",
           "time_speed_overlay"]
