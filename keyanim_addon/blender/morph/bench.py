"""A compositor frame of a morph rendered and timed, for the morph benchmark (benchmarks/bench_morph.py)."""

from __future__ import annotations

import os
import tempfile
import time
from typing import Callable

import bpy
import numpy as np

from ...core.morph import frames as morph
from . import field, nodes


def benchmark_frame(width: int, height: int, spec: morph.MorphSpec,
                    in_nodes: bool = False) -> Callable[[], float]:
    """A function that renders one compositor frame of the spec's morph and returns seconds.

    in_nodes: the feature warp computed by nodes (5.x) instead of read from baked maps.
    """
    scene = bpy.data.scenes.new("KeyAnim Morph Bench")
    tmp = tempfile.mkdtemp(prefix="keyanim_bench_")
    rng = np.random.default_rng(0)
    imgs = []
    for label in ("Source", "Target"):
        img = bpy.data.images.new(f"bench {label}", width, height, float_buffer=True)
        img.pixels.foreach_set(rng.random(width * height * 4).astype(np.float32))
        imgs.append(img)
    group = None
    maps = None
    if in_nodes:
        group = field.build_group(len(spec.source), spec.border)
    elif spec.method != "DISSOLVE":
        maps = nodes.bake_maps(spec, width, height, 2, tmp)
    node = nodes.add_morph_nodes(scene, spec.method, imgs[0], imgs[1], maps, 2, 1, spec.border, group=group)
    if in_nodes:
        field.set_lines(node, spec.source, spec.target, height)
        node.inputs["Warp"].default_value = 0.5
    node.inputs["Dissolve"].default_value = 0.5
    nodes.setup_render(scene, width, height, 1, 2)
    scene.render.filepath = os.path.join(tmp, "out_")
    scene.render.image_settings.file_format = "OPEN_EXR"

    def run() -> float:
        """Render frame 1 (warm) and time frame 2."""
        with bpy.context.temp_override(scene=scene):
            scene.frame_set(1)
            bpy.ops.render.render(write_still=False)
            scene.frame_set(2)
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=False)
            return time.perf_counter() - t0
    return run
