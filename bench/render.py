"""Where a software-GL frame's time goes: one camera of a task's scene, by image size, shadows, multisampling
and with every geom hidden.

    .venv/bin/python -m bench.render [--task transfer_cube] [--camera top] [--frames 40]

An image policy's evaluation with temporal ensemble renders a frame every control step, and the render is about
half of that step (`python -m bench.eval --breakdown-only`). This tells which of its costs a setting could remove:
the fixed cost of a frame (every geom hidden: context, clear, read-back), the geometry (the arms' meshes,
~60k triangles drawn per frame, the same at any size) and the fill (pixels x multisampling samples, and the
shadow pass). The scene is the project's (`maeact.envs.assets.load_physics`), one physics per configuration
(``vis.quality.offsamples`` is read when the GL context is made); the arms rest at the keyframe pose. Rendering
settings change the images (the last line: how much turning multisampling off does, before and after the resize
to a 60x80 policy input), so a dataset must be collected and evaluated under the same ones: the table is for
choosing them before a collection (`maeact collect --multisample 0`, which the policy's evaluation then reuses),
not for changing an existing dataset's. Run it alone: the core is measured.
"""

from __future__ import annotations

import argparse
import statistics
import time

import maeact  # noqa: F401  (sets MUJOCO_GL before dm_control loads)
from maeact.envs.assets import load_physics
from maeact.envs.render import DEFAULT_MULTISAMPLE
from maeact.envs.tasks import get_task

SIZES = ((24, 32), (120, 160), (480, 640))


def frame_ms(physics, camera: str, size: tuple[int, int], frames: int, scene_option=None) -> float:
    """Median wall time of one ``physics.render`` in ms (after 3 warm-up frames: the context and buffers)."""
    height, width = size
    times = []
    for i in range(frames + 3):
        t0 = time.perf_counter()
        physics.render(height=height, width=width, camera_id=camera, scene_option=scene_option)
        if i >= 3:
            times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


def no_geoms_option():
    """A scene option hiding every geom group: what is left is the frame's fixed cost."""
    from dm_control.mujoco.wrapper.core import MjvOption

    option = MjvOption()
    option.geomgroup[:] = 0
    return option


def msaa_image_difference(
    task, camera: str, size: tuple[int, int], policy_size: tuple[int, int], samples_default: int
) -> str:
    """What turning multisampling off changes in a frame (shadows off): the mean absolute difference in 0-255
    levels and the share of pixels differing by more than 10, at the render size and after the processor's
    resize to a policy's input size (``maeact.processor.resize_images``)."""
    import numpy as np
    import torch

    from maeact.processor import resize_images

    frames = []
    for samples in (samples_default, 0):
        physics = load_physics(task.model_file, shadows=False, offscreen=size, multisample=samples)
        frames.append(physics.render(height=size[0], width=size[1], camera_id=camera))
        physics.free()

    def compare(a: np.ndarray, b: np.ndarray) -> str:
        diff = np.abs(a.astype(np.float32) - b.astype(np.float32))
        return f"mean |diff| {diff.mean():.1f} levels, {(diff.max(-1) > 10).mean():.0%} of pixels by > 10"

    resized = [resize_images(torch.from_numpy(f.copy()).permute(2, 0, 1)[None], policy_size)[0].permute(1, 2, 0).numpy()
               for f in frames]  # fmt: skip
    return (
        f"MSAA {samples_default} vs 0, one frame (shadows off): at {size[0]}x{size[1]} {compare(*frames)}; "
        f"resized to {policy_size[0]}x{policy_size[1]} {compare(*resized)}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="transfer_cube")
    parser.add_argument("--camera", default="top")
    parser.add_argument("--frames", type=int, default=40, help="timed frames per cell (median)")
    args = parser.parse_args()
    task = get_task(args.task)
    head = ["shadows", "MSAA samples", *(f"{h}x{w}" for h, w in SIZES), f"{SIZES[1][0]}x{SIZES[1][1]}, no geoms"]
    print(f"# ms per frame (median of {args.frames}), task {args.task}, camera {args.camera}")
    print("| " + " | ".join(head) + " |")
    print("| --- |" + " --- |" * (len(head) - 1))
    for shadows in (False, True):
        for samples in (DEFAULT_MULTISAMPLE, 0):
            physics = load_physics(task.model_file, shadows=shadows, offscreen=max(SIZES), multisample=samples)
            cells = [frame_ms(physics, args.camera, size, args.frames) for size in SIZES]
            cells.append(frame_ms(physics, args.camera, SIZES[1], args.frames, no_geoms_option()))
            label = "default" if samples == DEFAULT_MULTISAMPLE else "off"
            times = " | ".join(f"{c:.1f}" for c in cells)
            print(f"| {'on' if shadows else 'off'} | {samples} ({label}) | {times} |")
            physics.free()
    print()
    print(msaa_image_difference(task, args.camera, SIZES[1], (60, 80), DEFAULT_MULTISAMPLE))


if __name__ == "__main__":
    main()
