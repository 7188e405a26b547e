"""Offscreen frame time: MuJoCo's default visual quality vs the video renderer's.

Renders the same ``--frames`` frames (640x480, the tracking camera of a walking-pose
robot moved along x) with the model's own visual settings (4x multisampling, 4096-pixel
shadow map) and with ``quad_jax.sim.render.render_settings`` (no multisampling, shadow map
of at most ``render.SHADOW_SIZE``), alternating the two ``--repeats`` times, and reports
the median milliseconds per frame and their ratio. Writes JSON.

Usage:
    python experiments/bench_render.py --out results/bench_render.json
        [--robot go1] [--frames 30] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout
from quad_jax.sim import render  # noqa: E402  (sets MUJOCO_GL before mujoco is imported)
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from quad_jax.robot.loader import load_robot  # noqa: E402


def frame_ms(renderer_model, data_model, frames: int) -> float:
    """Milliseconds per frame of a renderer built on ``renderer_model``."""
    with render._use_context_class(render._working_context_cls):
        renderer = mujoco.Renderer(renderer_model, height=480, width=640)
    data = mujoco.MjData(data_model)
    mujoco.mj_forward(data_model, data)
    camera = render._camera(data_model, "track", None)
    renderer.update_scene(data, camera=camera)
    renderer.render()  # first frame: context and buffers
    start = time.perf_counter()
    for i in range(frames):
        data.qpos[0] = 0.05 * i
        mujoco.mj_forward(data_model, data)
        renderer.update_scene(data, camera=camera)
        renderer.render()
    renderer.close()
    return 1000.0 * (time.perf_counter() - start) / frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--robot", default="go1")
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    model = load_robot(args.robot).mj_model
    render.make_renderer(model, 640, 480).close()  # finds the working GL backend
    variants = {"mujoco_default": model, "video_renderer": render.render_settings(model)}
    times = {name: [] for name in variants}
    for _ in range(args.repeats):
        for name, variant in variants.items():
            times[name].append(frame_ms(variant, model, args.frames))
    result = {
        "robot": args.robot, "backend": render.gl_backend(), "frames": args.frames,
        "size": [640, 480], "load_average": os.getloadavg()[0],
        "settings": {name: {"offsamples": int(m.vis.quality.offsamples),
                            "shadowsize": int(m.vis.quality.shadowsize)}
                     for name, m in variants.items()},
        "ms_per_frame_median": {name: float(np.median(t)) for name, t in times.items()},
        "ms_per_frame_all": times,
    }
    med = result["ms_per_frame_median"]
    result["video_renderer_vs_default"] = med["video_renderer"] / med["mujoco_default"]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: result[k] for k in ("backend", "ms_per_frame_median",
                                              "video_renderer_vs_default")}))


if __name__ == "__main__":
    main()
